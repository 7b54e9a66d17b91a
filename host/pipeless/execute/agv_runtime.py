"""One physical AGV as the executor sees it: its client, pose estimate and wheel commands.

Wheel commands are DRIVE frames. The AGV client keeps one command in flight at a time, so
DRIVEs are never queued behind each other: a new one is sent only when the previous one is
answered, and it always carries the newest wanted speeds (stale speeds are never replayed).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from ..agv import AgvClient, Command
from ..control import EstimatorConfig, FirmwareClock, PoseEstimator, WheelLimiter
from ..model.create import wheelbase_mm
from ..model.pose import Pose


@dataclass
class AgvRuntime:
    name: str
    robot_id: int
    model: str
    client: AgvClient
    limits_speed: float = 200.0
    limits_accel: float = 200.0
    on_command: Callable[[str, str, dict], None] | None = None  # (agv, command, fields)
    initial_pose: Pose | None = None

    def __post_init__(self) -> None:
        wb = wheelbase_mm(self.model)
        self.est = PoseEstimator(EstimatorConfig(wheelbase_mm=wb), initial=self.initial_pose)
        self.limiter = WheelLimiter(wb, self.limits_speed, self.limits_accel)
        self.fwclock = FirmwareClock()
        self._want: tuple[int, int] = (0, 0)
        self._sent: tuple[int, int] = (0, 0)
        self._drive: Command | None = None
        self._last_tel_seq: object = None
        self.telemetry_count = 0
        self.battery: list[tuple[float, float]] = []  # (t, percent) samples
        self.events: list = []
        self.dead_since: float | None = None
        self.docked_at: str | None = None

    # -- inputs ---------------------------------------------------------------------------
    def ingest(self, now: float) -> list:
        """Feed new telemetry to the estimator; return the AGV events that arrived."""
        tel = self.client.telemetry
        if tel is not None and (tel.received_at, tel.seq) != self._last_tel_seq:
            self._last_tel_seq = (tel.received_at, tel.seq)
            self.telemetry_count += 1
            t_host = self.fwclock.to_host(int(tel.t_ms), tel.received_at)
            x, y, th = tel.pose
            self.est.on_odometry(t_host, x, y, th)
            soc = tel.soc_pct
            if soc is not None and (not self.battery or now - self.battery[-1][0] >= 1.0):
                self.battery.append((now, soc))
        evs = self.client.pop_events()
        self.events.extend(evs)
        if self.client.dead or not self.link_ok(now):
            if self.dead_since is None:
                self.dead_since = now
        else:
            self.dead_since = None
        return evs

    def link_ok(self, now: float) -> bool:
        return self.client.connected and self.client.link_up

    @property
    def battery_pct(self) -> float | None:
        tel = self.client.telemetry
        return None if tel is None else tel.soc_pct

    @property
    def fw_state(self) -> str:
        tel = self.client.telemetry
        return "?" if tel is None else tel.state

    def pose(self, now: float) -> Pose | None:
        return self.est.pose(now)

    # -- wheel commands -------------------------------------------------------------------
    def drive(self, now: float, left: float, right: float) -> None:
        self._want = (int(round(left)), int(round(right)))
        self.est.on_command(now, left, right)
        self._flush(now)

    def _flush(self, now: float) -> None:
        if self._drive is not None and not self._drive.finished:
            return
        if self._want == self._sent and self._drive is not None and self._drive.ok:
            return
        if not self.client.connected:
            return
        self._drive = self.client.drive(*self._want)
        self._sent = self._want
        if self.on_command:
            self.on_command(self.name, "DRIVE", {"left": self._want[0], "right": self._want[1]})

    def service(self, now: float) -> None:
        """Resend the wanted speeds once the previous DRIVE is answered (called every tick)."""
        if self._want != self._sent or (self._drive is not None and self._drive.finished
                                         and not self._drive.ok):
            self._flush(now)

    def halt(self, now: float) -> None:
        """Wheels to zero through the limiter's state as well (the next move starts at rest)."""
        self.limiter.reset()
        self.drive(now, 0, 0)

    def drive_dropped(self, now: float, grace_s: float = 0.4) -> bool:
        """The firmware stopped driving on its own (the Create left Safe mode on a cliff,
        or the watchdog) and the EVENT saying so was lost on the radio: telemetry received
        `grace_s` after our last non-zero DRIVE was acknowledged still shows IDLE. The
        wanted speeds are unchanged, so without this nothing would be sent again."""
        d = self._drive
        if self._sent == (0, 0) or d is None or not d.finished or not d.ok:
            return False
        tel = self.client.telemetry
        t_ack = getattr(d, "finished_at", None)
        return (tel is not None and t_ack is not None and tel.state == "IDLE"
                and tel.received_at >= t_ack + grace_s)

    @property
    def stop_delivered(self) -> bool:
        """The wheels were last set to zero and the firmware has acknowledged it (a motion
        command sent before that would be refused BUSY while it still drives)."""
        d = self._drive
        return self._sent == (0, 0) and (d is None or d.finished)

    @property
    def wheels_idle(self) -> bool:
        return self._want == (0, 0) and self._sent == (0, 0)

    def back_out(self, distance_mm: float) -> Command:
        """Reverse out of a lane: UNDOCK when the firmware knows it is docked or stands
        against the end stop (bumper pressed: booted on a charger, resumed after a power
        cut; the firmware accepts UNDOCK from IDLE then), else (stopped half-way out of the
        lane) a closed-loop MOVE back, which the firmware accepts from IDLE."""
        tel = self.client.telemetry
        state = self.fw_state
        # The DOCKED event arrives before the next telemetry frame says so (5 Hz): an AGV the
        # executor has just seen dock (docked_at) whose telemetry still shows the docking is
        # docked. (Seen on a resume, where an operation already done is skipped at once.)
        docked = state == "DOCKED" or (self.docked_at is not None and state != "IDLE")
        # At the plant's speed limit (the vessel's spill limit), not the firmware's docking
        # speed: a straight reverse follows no tape, so nothing here needs it slower, and the
        # firmware ramps the move at the acceleration limit at both ends.
        speed = self.limits_speed
        if docked or (state == "IDLE" and tel is not None and tel.bumper):
            return self.command("UNDOCK", distance_mm=distance_mm, speed_mm_s=speed)
        return self.command("MOVE", distance_mm=-abs(distance_mm), speed_mm_s=speed)

    def command(self, name: str, **kw) -> Command:
        """A firmware motion or other command (DOCK, UNDOCK, STOP, SET_PARAM …), journaled."""
        fn = getattr(self.client, name.lower())
        cmd = fn(**kw)
        if name in ("DOCK", "UNDOCK", "STOP", "MOVE", "TURN"):
            self._want = self._sent = (0, 0)
            self.limiter.reset()
        if self.on_command:
            self.on_command(self.name, name, dict(kw))
        return cmd
