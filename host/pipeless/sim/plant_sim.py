"""SimPlant: one single-threaded loop stepping every Create, firmware and radio link.

Order inside one step from t0 to t1 (all robots, in plant order):
  1. the Create bodies integrate t0 -> t1 (15 ms sensor ticks, reflexes, battery);
  2. each Create parses the OI bytes that reached it by t1 and queues its replies;
  3. each firmware gets the radio and OI bytes that arrived by t1, runs to t1, and its
     output goes onto the OI line and the radio uplink, stamped t1.
Host code reads/writes through sim.transport(name) between steps.
"""

from __future__ import annotations

import math
from dataclasses import replace

from ..model.clock import SimClock
from ..link.base import LinkError, Transport
from ..model.plant import Plant, Pose
from .body import Body
from ..protocol.eeprom import eeprom_image
from .firmware import Firmware
from .lines import RadioLink, SerialLine
from .oi_device import OIDevice
from .params import CreateParams, RadioParams, create_params_for
from .rng import substream
from .world import Floor


class SimError(ValueError):
    """Bad use of the simulator (unknown AGV name, time going back, bad fault value)."""


class SimRobot:
    """One simulated AGV: Create body + OI device + firmware + its two radio directions."""

    def __init__(self, name: str, robot_id: int, params: CreateParams, pose: Pose, seed: int,
                 floor: Floor, radio: RadioParams, firmware: str, key: bytes | None = None) -> None:
        """key: the robot's signing key, written into its emulated EEPROM (None: unkeyed)."""
        self.name = name
        self.robot_id = robot_id
        self.firmware = firmware
        self.keyed = key is not None
        self.params = params
        self.body = Body(params, pose, substream(seed, "body", name), floor)
        oi_baud = 115200 if params.model == 2 else 57600
        self.oi = OIDevice(self.body, substream(seed, "oi", name), line_baud=oi_baud)
        self.to_create = SerialLine(oi_baud)
        self.to_fw = SerialLine(oi_baud)
        self.down = RadioLink(radio, substream(seed, "radio", name, "down"))  # host -> AGV
        self.up = RadioLink(radio, substream(seed, "radio", name, "up"))      # AGV -> host
        self.fw = Firmware(firmware, robot_id=robot_id, oi_model=params.model,
                           radio_baud=radio.baud, oi_baud=oi_baud,
                           eeprom=eeprom_image(robot_id, params.model, key) if key else None)
        if params.boot_text:
            self.to_fw.send(params.boot_text, params.boot_text_delay_s)
        self._transport: SimTransport | None = None

    def reboot(self, now: float) -> None:
        """The Mega resets at `now` (power blip, brown-out): the firmware starts over from
        its EEPROM (key, timestamp mark), as a real board would; the Create carries on."""
        eeprom = self.fw.eeprom()
        self.fw.close()
        self.fw = Firmware(self.firmware, robot_id=self.robot_id, oi_model=self.params.model,
                           radio_baud=self.down.params.baud,
                           oi_baud=115200 if self.params.model == 2 else 57600, eeprom=eeprom,
                           start_s=now)

    # -- the view other stages use --------------------------------------------------------
    @property
    def pose(self) -> Pose:
        """Ground truth pose (mm, rad)."""
        return self.body.pose

    @property
    def battery_pct(self) -> float:
        return self.body.battery_pct

    @battery_pct.setter
    def battery_pct(self, pct: float) -> None:
        if not 0.0 <= pct <= 100.0:
            raise SimError(f"{self.name}: battery_pct must be 0..100, got {pct}")
        self.body.charge_mah = self.body.capacity_mah * pct / 100.0

    @property
    def bumper(self) -> bool:
        """True while the front bumper is pressed (either switch)."""
        return bool(self.body.bumps)

    @property
    def bump_bits(self) -> int:
        return self.body.bumps

    @property
    def docked_at(self) -> str | None:
        return self.body.floor.docked_station(self.body.pose)

    @property
    def wheel_speeds(self) -> tuple[float, float]:
        """Actual (left, right) wheel speeds, mm/s, as the encoders see them."""
        return (self.body.w_l, self.body.w_r)

    @property
    def commanded_wheels(self) -> tuple[float, float]:
        """(left, right) mm/s the Create was last told to drive (the OI drive command)."""
        return (self.body.cmd_l, self.body.cmd_r)

    @property
    def oi_mode(self) -> int:
        return self.oi.mode

    # -- stepping ---------------------------------------------------------------------------
    def step_body(self, t1: float) -> None:
        self.body.advance(t1, self.oi.on_sensor_tick)
        if self.oi.out:
            self.to_fw.send(bytes(self.oi.out), t1)
            self.oi.out.clear()

    def step_io(self, t1: float) -> None:
        # (The emptiness checks skip calls in the common idle case: this is the hot loop.)
        if self.to_create._q:
            data = self.to_create.receive(t1)
            if data:
                self.oi.feed(data)
                if self.oi.out:
                    self.to_fw.send(bytes(self.oi.out), t1)
                    self.oi.out.clear()
        fw = self.fw
        down = self.down
        if down._q or down._partial:
            fw.radio_rx(down.receive(t1))
        if self.to_fw._q:
            fw.oi_rx(self.to_fw.receive(t1))
        fw.advance(t1)
        out = fw.oi_tx()
        if out:
            self.to_create.send(out, t1)
        out = fw.radio_tx()
        if out:
            self.up.send(out, t1)

    def close(self) -> None:
        self.fw.close()


class SimTransport(Transport):
    """The host end of one AGV's radio link (`sim://NAME`)."""

    def __init__(self, sim: "SimPlant", robot: SimRobot) -> None:
        self.uri = f"sim://{robot.name}"
        self._sim = sim
        self._robot = robot
        self._closed = False

    def write(self, data: bytes) -> None:
        if self._closed:
            raise LinkError(f"{self.uri}: transport is closed")
        self._robot.down.send(bytes(data), self._sim.now)

    def read(self) -> bytes:
        if self._closed:
            raise LinkError(f"{self.uri}: transport is closed")
        return self._robot.up.receive(self._sim.now)

    def close(self) -> None:
        self._closed = True


class Faults:
    """Fault injection on a running SimPlant (radio, wheels, OI line)."""

    def __init__(self, sim: "SimPlant") -> None:
        self._sim = sim

    def _links(self, name: str, direction: str) -> list[RadioLink]:
        r = self._sim._robot(name)
        if direction == "both":
            return [r.down, r.up]
        if direction == "down":
            return [r.down]
        if direction == "up":
            return [r.up]
        raise SimError(f"direction must be 'up' (AGV->host), 'down' (host->AGV) or 'both', got {direction!r}")

    def radio_loss(self, name: str, p: float, direction: str = "both") -> None:
        """Frame loss probability 0..1 on one AGV's link."""
        if not 0.0 <= p <= 1.0:
            raise SimError(f"radio loss must be 0..1, got {p}")
        for link in self._links(name, direction):
            link.fault.loss = p

    def radio_latency(self, name: str, seconds: float, direction: str = "both") -> None:
        if seconds < 0:
            raise SimError(f"radio latency must be >= 0, got {seconds}")
        for link in self._links(name, direction):
            link.fault.latency_s = seconds

    def radio_jitter(self, name: str, seconds: float, direction: str = "both") -> None:
        if seconds < 0:
            raise SimError(f"radio jitter must be >= 0, got {seconds}")
        for link in self._links(name, direction):
            link.fault.jitter_s = seconds

    def kill_link(self, name: str, direction: str = "both") -> None:
        """Every frame is lost from now on (frames in the air are lost too)."""
        for link in self._links(name, direction):
            link.fault.dead = True
            link._q.clear()

    def restore_link(self, name: str, direction: str = "both") -> None:
        for link in self._links(name, direction):
            link.fault.dead = False

    def latency_spike(self, name: str, seconds: float, extra: float, direction: str = "both") -> None:
        """For the next `seconds`, frames sent on this link get `extra` seconds of latency."""
        if seconds < 0 or extra < 0:
            raise SimError(f"latency spike needs seconds >= 0 and extra >= 0, got {seconds}, {extra}")
        now = self._sim.now
        for link in self._links(name, direction):
            link.fault.spikes.append((now, now + seconds, extra))

    def wheel_drop(self, name: str, dropped: bool = True, wheels: str = "both") -> None:
        """Lift (dropped=True) or put back a wheel: packet 7 bits 2 (right) / 3 (left)."""
        bits = {"both": 0x0C, "left": 0x08, "right": 0x04, "caster": 0x10}.get(wheels)
        if bits is None:
            raise SimError(f"wheels must be both, left, right or caster, got {wheels!r}")
        body = self._sim._robot(name).body
        body.wheel_drops = (body.wheel_drops | bits) if dropped else (body.wheel_drops & ~bits)

    def oi_garbage(self, name: str, data: bytes) -> None:
        """Inject bytes on the OI line toward the firmware (noise, text, a stray reply)."""
        self._sim._robot(name).to_fw.send(bytes(data), self._sim.now)

    def oi_boot_text(self, name: str) -> None:
        """The Create prints its boot banner (Create 2 text; Create 1 has none by default)."""
        r = self._sim._robot(name)
        r.to_fw.send(r.params.boot_text or CREATE2_TEXT, self._sim.now)

    def fw_reboot(self, name: str) -> None:
        """That AGV's Mega resets now: its firmware boots again from its EEPROM (key and
        timestamp mark kept); the Create keeps its last wheel command until the booting
        firmware's start sequence takes it over."""
        self._sim._robot(name).reboot(self._sim.now)

    def oi_reset(self, name: str) -> None:
        """The Create resets (power blip): OI off, motors stop, banner on the line."""
        r = self._sim._robot(name)
        r.oi.reset()
        r.to_fw.send(bytes(r.oi.out), self._sim.now)
        r.oi.out.clear()


CREATE2_TEXT = b"\r\nbattery-current-zero 258\r\n"


class SimPlant:
    """The simulated plant. See pipeless.sim for the API contract."""

    def __init__(self, plant: Plant, seed: int = 0, firmware: str = "sil",
                 radio: RadioParams | None = None, agvs: list[str] | None = None,
                 create_params: dict[str, CreateParams] | None = None,
                 keys: dict[str, bytes | None] | None = None) -> None:
        """keys: signing keys by AGV name, instead of the plant file's key_file entries."""
        self.plant = plant
        self.seed = int(seed)
        self.clock = SimClock()
        self.radio = radio or RadioParams()
        self.floor = Floor(plant)
        names = [a.name for a in plant.agvs] if agvs is None else list(agvs)
        known = {a.name for a in plant.agvs}
        for n in names:
            if n not in known:
                raise SimError(f"no AGV named {n!r} in plant {plant.name!r} (has {', '.join(sorted(known))})")
        self.robots: dict[str, SimRobot] = {}
        for spec in plant.agvs:
            if spec.name not in names:
                continue
            try:
                params = (create_params or {}).get(spec.name) or create_params_for(spec.model)
            except ValueError as exc:
                raise SimError(f"AGV {spec.name!r}: {exc}") from None
            params = replace(params, capacity_mah=plant.battery_capacity_mah)
            self.robots[spec.name] = SimRobot(
                spec.name, spec.robot_id, params, plant.start_pose(spec), self.seed,
                self.floor, self.radio, firmware,
                key=keys[spec.name] if keys and spec.name in keys else spec.signing_key())
        self._order = list(self.robots.values())
        self.faults = Faults(self)
        self.steps = 0
        self._discs: tuple = ()

    @property
    def now(self) -> float:
        return self.clock.now()

    def _robot(self, name: str) -> SimRobot:
        try:
            return self.robots[name]
        except KeyError:
            raise SimError(f"no simulated AGV named {name!r} (have {', '.join(self.robots)})") from None

    def transport(self, agv_name: str) -> SimTransport:
        """The host end of that AGV's radio link (one per AGV; repeated calls return it)."""
        r = self._robot(agv_name)
        if r._transport is None or r._transport._closed:
            r._transport = SimTransport(self, r)
        return r._transport

    def firmware(self, agv_name: str) -> Firmware:
        """The firmware instance running that AGV (for measurement tools)."""
        return self._robot(agv_name).fw

    def ground_truth(self) -> dict[str, Pose]:
        return {n: r.pose for n, r in self.robots.items()}

    def step(self, dt: float = 0.005) -> None:
        """Advance the world, every Create, every firmware and the radio by dt seconds."""
        if not dt > 0 or math.isinf(dt):
            raise SimError(f"step dt must be > 0 seconds, got {dt}")
        t1 = self.now + dt
        robots = self._order
        if len(robots) > 1:
            discs = tuple((r.body.x, r.body.y, r.params.radius_mm) for r in robots)
            if discs != self._discs:   # someone moved: refresh everyone's obstacles
                self._discs = discs
                for i, r in enumerate(robots):
                    r.body.set_others(discs[:i] + discs[i + 1:])
        for r in robots:
            r.step_body(t1)
        for r in robots:
            r.step_io(t1)
        self.clock.advance_to(t1)
        self.steps += 1

    def advance_to(self, t: float, dt: float = 0.005) -> None:
        """Step until sim.now == t (the last step is shortened to land exactly)."""
        if t < self.now - 1e-12:
            raise SimError(f"cannot advance back in time: {t} < {self.now}")
        while self.now < t - 1e-9:
            self.step(min(dt, t - self.now))

    def close(self) -> None:
        for r in self.robots.values():
            r.close()
