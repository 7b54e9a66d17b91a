"""The encoder experiments of the 2015 report (§2.4 Tables 1-2, §3.6.2 Tables 3-4) in
simulation. The report: Garza et al., Advanced AGV Drive Control in a Pipeless Plant, group
project report, TU Dortmund, April 2015.

Each run is a fresh single-AGV SimPlant on an empty floor, running the real firmware,
driven through sim.transport() with the protocol codec exactly as a host would:

* host-stop (the 2015 method): DRIVE at the test speed (re-sent on every TELEMETRY as
  the 2015 host did, which also feeds the link watchdog); on every TELEMETRY (one per 200
  ms OI poll) compare the accumulated distance/angle with the target; STOP when reached.
* firmware-stop: one MOVE / TURN command; the firmware stops on its own odometry and
  reports MOVE_DONE / TURN_DONE (the host only PINGs to feed the watchdog). The robot is
  first calibrated as a real one would be in a lab (--no-calibration skips it):
  calibrate_ground measures straight DRIVEs with a "tape measure" (ground truth) against
  the firmware's odometry and sets ODOM_SCALE_PPM (slow, forward), ODOM_REVERSE_PPM
  (slow, backward) and ODOM_SLIP_PPM (fast, 200 mm/s); then calibrate_wheelbase measures
  a 360 degree firmware turn at 100 mm/s and sets WHEELBASE_UM (the firmware scales
  Create 1 angles by 258 mm / WHEELBASE_UM). Host-stop runs keep the factory defaults:
  the 2015 robot was not calibrated.
* profiles: DRIVE every 100 ms following a rectangular or a ramp (trapezoid) profile for
  10 s, then STOP. The ramp keeps the rectangle's area: peak v_max = min(200, 1.5 v)
  mm/s, ramp time T (v_max - v) / v_max at each end (the 2015 report's §3.6.1 procedure with
  the area rule made consistent), commanded in 100 ms slots at the slot-centre value.

Ground truth = what the robot really travelled: the straight-line displacement of the
simulated body (the 2015 system used a tape measure) or its unwrapped heading change.
The start of each run is offset by (i + 0.5) / runs of three 200 ms poll periods (40
of the Create's 15 ms ticks, after which poll and tick timing repeat) so that the ten
runs sample that phase evenly (in 2015 it was random); everything else random,
including the Create's tick phase, comes from the run's seed.

How the simulator was fitted (Tables 1-4 jointly)
-------------------------------------------------
Two things are modelled apart. The 2015 measurement chain (Chain2015): the 200 ms OI
poll, the physical XBee (12 ms + 0..4 ms a frame) and one fixed delay the 2015 PC added
before its stop went out (at most 0.1 s). It exists only in the host-stop runs (Tables
1-2). The robot's physics (params.CreateParams, shared with every simulated run): the
wheel servo (first order, tau 0.09 s, no deficit, not fitted), its speed-up limit
(accel_up_mm_s2: the Create brings a step in the drive command up to speed at its own
rate) and its braking limit (accel_down_mm_s2: it stops much harder than it starts), the
Create 1 encoder (0.267 mm a count, deltas truncated on
every OI read), and what the encoders cannot see: ground travel per encoder mm
(ground_scale, ground_scale_reverse backwards), steady traction slip above 80 mm/s
(slip_k; the onset is the firmware's PL_WHEEL_SLIP_ONSET_MM_S) and the effective turning
wheelbase (wheelbase_ratio). The ground follows the wheels: a speed-up never spins the
tyres, so what the encoders count during a start is what the robot drove.

Which rows bound what. The rectangles of Table 4 lose 2-6 % where the ramps of the same
area (Table 3) lose 0.3-3 %: the difference is the speed-up limit, which a step from
standstill meets in full and the ramp's 100 ms steps (2-40 mm/s) mostly not; the ramps'
remaining loss at 150-190 mm/s (peak 200 mm/s for 5-9 s) is the steady slip. The braking
limit shows only where a stop comes at full speed: the rectangle's end (a ramp's last
100 ms steps are small) and every host-stop move of Table 1. The rectangle at 190 mm/s
can end ~60 mm short of the ramp only if its final stop gives back little (it coasts
~24 mm at 900 mm/s^2, ~17 mm at 1750, where the first-order tau * v takes over), so
Tables 3-4 at 150-190 bound it from below and Table 1's overshoot at 150-200 (less
coast, less overshoot) from above. Tables 3-4
at 50 mm/s (501 and 504 mm in 10 s, below the slip onset, a small step) fix ground_scale
near 1. Table 1 is the 2015 host stopping on the odometry it summed: the overshoot is half
a poll of travel on average, the radio and the braking (quadratic in speed once braking
is rate-limited), less the slip at speed; it bounds the PC's delay (at 50 mm/s the whole
overshoot is 2.5 mm, less than half a poll) and, backwards, the reverse factor; it
bounds the speed-up limit only weakly (the encoders see the slow start). Table 2 bounds
the wheelbase.

The fit (python -m pipeless.sim.odometry_fit, minutes of CPU, not in the tests) is a
damped Gauss-Newton on every row's residual in units of its bar (row_bar: the 2015
samples' standard deviation for Tables 1-2, 1 % of target for Tables 3-4), each
parameter inside physical bounds. --cv fits on every three tables from the nominal values
and predicts the fourth. The fitted values are the defaults (params.py, CHAIN_2015);
tests/host/sim checks that they keep every row within 1.5 bars and firmware-stop within
0.5 % / 1 %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

from ..model.plant import AgvSpec, Limits, Plant, Pose
from ..protocol import Message, StreamDecoder, enum_value
from ..protocol.scripted import ScriptedHost
from .params import CreateParams, RadioParams, create_params_for
from .plant_sim import SimPlant
from .rng import substream

DT = 0.005
POLL_S = 0.2

# The 2015 report's published figures: speed -> (mean, error %).
SEED_LINEAR = {50: (502.5, 0.5), -50: (504.0, 0.8), 100: (521.7, 4.2), -100: (535.1, 6.5),
               150: (541.6, 7.7), -150: (541.8, 7.7), 200: (542.8, 7.9), -200: (548.5, 8.8)}
SEED_ANGULAR = {50: (378.0, 4.8), 100: (380.6, 5.4), 150: (385.6, 6.6), 200: (391.6, 8.1)}
SEED_PROFILE = {
    ("ramp", 50): (501.0, 0.2), ("ramp", 100): (1003.0, 0.3), ("ramp", 150): (1480.0, 1.3),
    ("ramp", 190): (1843.0, 3.0),
    ("rectangular", 50): (504.0, 0.8), ("rectangular", 100): (980.0, 2.0),
    ("rectangular", 150): (1440.0, 4.0), ("rectangular", 190): (1780.0, 6.3),
}
# The 2015 samples behind Tables 1-2: their spread is the bar a simulated mean must meet.
SEED_LINEAR_SAMPLES = {
    50: (509, 501, 509, 498, 493, 515, 510, 492, 495, 503),
    -50: (515, 503, 502, 503, 512, 497, 498, 495, 515, 500),
    100: (512, 532, 510, 512, 533, 518, 535, 506, 524, 535),
    -100: (522, 516, 544, 530, 555, 526, 545, 536, 536, 541),
    150: (511, 563, 524, 512, 557, 556, 574, 558, 523, 538),
    -150: (563, 516, 530, 543, 553, 529, 513, 565, 570, 536),
    200: (556, 596, 518, 559, 518, 521, 515, 515, 555, 575),
    -200: (543, 550, 570, 542, 518, 573, 560, 577, 564, 578)}
SEED_ANGULAR_SAMPLES = {50: (382, 380, 370, 377, 385), 100: (376, 380, 377, 382, 388),
                        150: (388, 395, 373, 382, 390), 200: (420, 373, 390, 385, 390)}
# Tables 3-4 are one drive each (no spread): the bar is this share of the target.
PROFILE_BAR = 0.01
LINEAR_MM = 500.0
TURN_DEG = 360.0
PROFILE_S = 10.0
METHODS = ("host-stop", "firmware-stop")


def _sd(xs) -> float:
    m = sum(xs) / len(xs)
    return math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1))


def row_bar(row: tuple) -> float:
    """How far a simulated mean may be from the 2015 mean, in the row's unit: the 2015
    samples' standard deviation (Tables 1-2), 1 % of target for the single drives of
    Tables 3-4. row = ("T1" | "T2" | "T3" | "T4", speed)."""
    table, speed = row
    if table == "T1":
        return _sd(SEED_LINEAR_SAMPLES[speed])
    if table == "T2":
        return _sd(SEED_ANGULAR_SAMPLES[speed])
    return PROFILE_BAR * speed * PROFILE_S


class BenchError(RuntimeError):
    """A bench run did not complete (firmware never ready, motion never ended)."""


def bench_plant() -> Plant:
    """An empty floor with one Create 1 at the origin, like the 2015 report's test area."""
    return Plant(name="odometry-bench", floor=(-4000.0, 4000.0, -4000.0, 4000.0),
                 limits=Limits(), stations={},
                 agvs=[AgvSpec("agv1", 1, "create1", "sim://agv1", Pose(0.0, 0.0, 0.0))])


class BenchHost:
    """A minimal step-driven host on one sim transport (codec only, no client package)."""

    def __init__(self, sim: SimPlant, name: str = "agv1") -> None:
        self.sim = sim
        self.robot = sim.robots[name]
        self.tr = sim.transport(name)
        self.dec = StreamDecoder()
        self.host = ScriptedHost()
        self.telemetry: dict | None = None
        self.tel_count = 0
        self.events: list[dict] = []
        self.infos: list[dict] = []
        self.params: dict[int, int] = {}
        self._last_tx = 0.0

    def send(self, name: str, **fields) -> int:
        self.tr.write(self.host.frame(name, **fields))
        self._last_tx = self.sim.now
        return self.host.seq

    def step(self) -> bool:
        """One sim step; True if a new TELEMETRY arrived."""
        self.sim.step(DT)
        new = False
        for m in self.dec.feed(self.tr.read()):
            if not isinstance(m, Message):
                continue
            self.host.observe(m)
            if m.name == "TELEMETRY":
                self.telemetry = m.fields
                self.tel_count += 1
                new = True
            elif m.name == "EVENT":
                self.events.append(m.fields)
            elif m.name == "INFO":
                self.infos.append(m.fields)
            elif m.name == "PARAM":
                self.params[m.fields["param"]] = m.fields["value"]
        return new

    def keepalive(self) -> None:
        # as often as the AGV client while moving (agv/client.py KEEPALIVE_MOVING_S):
        # the firmware watchdog is 250 ms, and the radio may lose a frame or two
        if self.sim.now - self._last_tx >= 0.04 - 1e-9:
            self.send("PING")

    def wait(self, cond: Callable[[], bool], timeout: float, what: str) -> None:
        end = self.sim.now + timeout
        while not cond():
            if self.sim.now >= end:
                raise BenchError(f"timed out after {timeout} s waiting for {what}")
            self.step()
            self.keepalive()

    def ready(self) -> None:
        """Boot, OI up (Safe/Full, IDLE), HELLO answered."""
        idle = enum_value("fw_state", "IDLE")
        self.wait(lambda: self.telemetry is not None and self.telemetry["fw_state"] == idle
                  and self.telemetry["oi_mode"] in (2, 3), 5.0, "the firmware to report IDLE")
        self.tr.write(self.host.hello())
        self.wait(lambda: bool(self.infos), 2.0, "INFO after HELLO")

    def idle_for(self, seconds: float) -> None:
        end = self.sim.now + seconds
        while self.sim.now < end - 1e-9:
            self.step()
            self.keepalive()

    def settle(self) -> None:
        """Wait until the wheels have stood still for 0.3 s."""
        still_since = None
        end = self.sim.now + 10.0
        while self.sim.now < end:
            self.step()
            self.keepalive()
            b = self.robot.body
            if b.w_l == 0.0 and b.w_r == 0.0 and b.cmd_l == 0.0 and b.cmd_r == 0.0:
                still_since = self.sim.now if still_since is None else still_since
                if self.sim.now - still_since >= 0.3:
                    return
            else:
                still_since = None
        raise BenchError("the robot did not come to rest within 10 s")


@dataclass(frozen=True)
class Chain2015:
    """The 2015 measurement chain of the host-stop method, apart from the robot.

    The 2015 Arduino polled the Create's distance/angle every 200 ms (opcode 142) and
    relayed each reading over the XBee to the PC, whose TestRobot loop summed them and,
    once the sum reached the target, sent a zero velocity back through the XBee and the
    Arduino to the OI. The bench has the same shape: the firmware's TELEMETRY carries the
    200 ms OI poll, the radio is the physical XBee (RadioParams' 12 ms + 0..4 ms per frame,
    SimPlant's default), and what the 2015 PC added before its stop went out is one fixed
    delay after the crossing reading arrives (stop_delay_s, its GUI loop and serial write:
    bounded to 0.1 s in the fit). Nothing in that chain depends on the robot's speed; the
    overshoot growing with speed is the poll (half a poll of travel on average) and the
    braking. Only the host-stop runs use it; open-loop profiles and firmware moves have no
    stop decision.
    """

    stop_delay_s: float = 0.0


# Fitted jointly with the robot's physics (odometry_fit).
CHAIN_2015 = Chain2015(stop_delay_s=0.0)


@dataclass
class BenchConfig:
    runs: int = 10
    seed: int = 0
    firmware: str = "sil"
    params: CreateParams = field(default_factory=lambda: create_params_for("create1"))
    radio: RadioParams = field(default_factory=RadioParams)
    chain: Chain2015 = CHAIN_2015
    # firmware-stop runs on a robot calibrated as a user would do it (calibrate_ground,
    # calibrate_wheelbase); None = uncalibrated (the firmware's default).
    wheelbase_um: int | None = None
    odom_scale_ppm: int | None = None
    odom_reverse_ppm: int | None = None
    odom_slip_ppm: int | None = None


def _sim(cfg: BenchConfig, *key) -> SimPlant:
    run_seed = substream(cfg.seed, "odometry-bench", *key).getrandbits(32)
    return SimPlant(bench_plant(), seed=run_seed, firmware=cfg.firmware, radio=cfg.radio,
                    create_params={"agv1": cfg.params})


def _start(cfg: BenchConfig, i: int, *key) -> tuple[SimPlant, BenchHost]:
    sim = _sim(cfg, *key, i)
    host = BenchHost(sim)
    host.ready()
    if "firmware-stop" in key or "calibration" in key:
        _apply_calibration(host, cfg)
    # Spread the starts evenly over three polls: 3 x 200 ms = 40 of the Create's 15 ms
    # sensor ticks, the period after which poll and tick timing repeat.
    host.idle_for(3 * POLL_S * (i + 0.5) / cfg.runs)
    return sim, host


def _set_param(host: BenchHost, name: str, value: int) -> None:
    pid = enum_value("param", name)
    host.params.pop(pid, None)
    host.send("SET_PARAM", param=pid, value=int(value))
    host.wait(lambda: host.params.get(pid) == int(value), 2.0, f"PARAM {name} = {value}")


def _apply_calibration(host: BenchHost, cfg: BenchConfig) -> None:
    for name, value in (("ODOM_SCALE_PPM", cfg.odom_scale_ppm),
                        ("ODOM_REVERSE_PPM", cfg.odom_reverse_ppm),
                        ("ODOM_SLIP_PPM", cfg.odom_slip_ppm), ("WHEELBASE_UM", cfg.wheelbase_um)):
        if value is not None:
            _set_param(host, name, value)


def exact_calibration(p: CreateParams) -> dict[str, int]:
    """The ODOM_* params a perfect calibration of a simulated Create would find (its
    ground model as the firmware's law states it; the per-robot wheel scale and slip
    noise are left out). For tests that need a calibrated robot without measuring one."""
    return {"ODOM_SCALE_PPM": int(round(p.ground_scale * 1e6)),
            "ODOM_REVERSE_PPM": int(round(p.ground_scale_reverse * 1e6)),
            "ODOM_SLIP_PPM": int(round(p.slip_k * max(0.0, 200.0 - p.slip_onset_mm_s) ** 2 * 1e6)),
            "WHEELBASE_UM": int(round(p.wheelbase_mm * p.wheelbase_ratio * 1000))}


def set_params(host: BenchHost, values: dict[str, int]) -> None:
    """SET_PARAM each (name, value) and wait for the firmware's PARAM answer."""
    for name, value in values.items():
        _set_param(host, name, value)


# Ground calibration runs (calibrate_ground): a straight DRIVE, long enough that the
# speed-up and the stop are a small part of it.
CAL_SLOW_MM_S, CAL_FAST_MM_S, CAL_DRIVE_S = 50, 200, 15.0
CAL_ACCEL_MM_S2 = 200   # the firmware's default ACCEL_MM_S2
# Every bench run draws a new robot (per-wheel scale sigma 0.2 %, slip noise): each
# calibration measurement is the mean over this many of them, so that it calibrates the
# population the runs average over, not one draw.
CAL_REPEATS = 4


def drive_run(cfg: BenchConfig, speed: int, seconds: float, i: int = 0) -> tuple[float, float]:
    """One open-loop straight DRIVE at `speed` for `seconds` on the i-th calibration robot
    with cfg's calibration params; returns (real distance, the firmware's odometry
    distance) once the robot stands, both in mm. The i-th robot is the same for every
    speed, as a lab drives one robot slowly, backwards and fast: each ratio then measures
    its own effect, not also the difference between two sets of robots."""
    sim, h = _start(cfg, i, "calibration", "ground")
    try:
        b = h.robot.body
        x0, y0 = b.x, b.y
        d0 = h.telemetry["distance_mm"]
        t0 = sim.now
        t_end = t0 + seconds
        # Speed up as the firmware's own moves do (ACCEL_MM_S2), in 20 ms steps, so that the
        # drive is the kind of motion the calibration will correct.
        v = 0
        while sim.now < t_end:
            slot = math.floor((sim.now - t0) / 0.02 + 1e-9) + 1
            ramp = int(min(abs(speed), CAL_ACCEL_MM_S2 * 0.02 * slot))
            if ramp != abs(v):
                v = int(math.copysign(ramp, speed))
                h.send("DRIVE", left_mm_s=v, right_mm_s=v)
            if h.step():
                h.send("DRIVE", left_mm_s=v, right_mm_s=v)
        h.send("STOP")
        h.settle()
        n = h.tel_count
        h.wait(lambda: h.tel_count >= n + 2, 2.0, "TELEMETRY after the stop")
        return math.hypot(b.x - x0, b.y - y0), abs(h.telemetry["distance_mm"] - d0)
    finally:
        sim.close()


def calibrate_ground(cfg: BenchConfig) -> tuple[int, int, int]:
    """(ODOM_SCALE_PPM, ODOM_REVERSE_PPM, ODOM_SLIP_PPM) from three measured straight
    drives, as in a lab with a tape measure.

    The wheel encoders cannot see how far the ground really moves per wheel turn (rolling
    radius), that it moves a little further per turn backwards, nor the traction slip at
    speed. First a slow drive forward (50 mm/s for 15 s, below the slip onset): scale =
    real / odometry. With that scale set, a slow drive backwards: reverse = real /
    odometry. Then a fast drive forward (200 mm/s for 10 s): slip = 1 - real / odometry.
    Each drive speeds up at the firmware's default acceleration. The fast drive's speed-up and stop are slower than 200 mm/s, so its slip comes out a
    few per cent low (the firmware weights the slip by the modelled wheel speed along the
    law in pl_wheel.h, so it need not know the profile).
    """
    def ratio(c: BenchConfig, speed: int) -> float:
        runs = [drive_run(c, speed, CAL_DRIVE_S, i) for i in range(CAL_REPEATS)]
        return sum(real for real, _ in runs) / sum(odo for _, odo in runs)

    base = replace(cfg, odom_scale_ppm=None, odom_reverse_ppm=None, odom_slip_ppm=None,
                   wheelbase_um=None)
    scale = int(round(1e6 * ratio(base, CAL_SLOW_MM_S)))
    base = replace(base, odom_scale_ppm=scale)
    reverse = int(round(1e6 * ratio(base, -CAL_SLOW_MM_S)))
    slip = max(0, int(round(1e6 * (1.0 - ratio(base, CAL_FAST_MM_S)))))
    return scale, reverse, slip


def calibrate_wheelbase(cfg: BenchConfig, speed: int = 100) -> int:
    """WHEELBASE_UM from one 360 degree firmware turn measured against ground truth.

    This is the calibration a user does on a real robot (turn 360 degrees, measure the
    real angle with the camera or a protractor): the firmware scales the Create 1's
    angle readings by 258 mm / WHEELBASE_UM, so a turn that really went theta degrees
    when the firmware believed 360 needs WHEELBASE_UM * 360 / theta.
    """
    base = replace(cfg, wheelbase_um=None)
    # with cfg's ground calibration; the mean over CAL_REPEATS robots (see there)
    theta = sum(turn_run(base, speed, "calibration", i) for i in range(CAL_REPEATS)) / CAL_REPEATS
    default = int(create_params_for("create1").wheelbase_mm * 1000)
    return int(round(default * TURN_DEG / theta))


def _stop_after_chain(h: BenchHost, cfg: BenchConfig, speed: float, left: int, right: int) -> None:
    """STOP once the 2015 chain's delay after the crossing reading has passed; until
    then the host keeps driving as it did (DRIVE on every TELEMETRY)."""
    t_stop = h.sim.now + cfg.chain.stop_delay_s
    while h.sim.now < t_stop - 1e-9:
        if h.step():
            h.send("DRIVE", left_mm_s=left, right_mm_s=right)
    h.send("STOP")


def linear_run(cfg: BenchConfig, speed: int, method: str, i: int) -> float:
    """One 500 mm move at `speed` (signed mm/s); returns the real distance travelled, mm."""
    sim, h = _start(cfg, i, "linear", speed, method)
    try:
        b = h.robot.body
        x0, y0 = b.x, b.y
        if method == "host-stop":
            d0 = h.telemetry["distance_mm"]
            h.send("DRIVE", left_mm_s=speed, right_mm_s=speed)
            end = sim.now + 3 * LINEAR_MM / abs(speed) + 5
            while True:
                if h.step():
                    if abs(h.telemetry["distance_mm"] - d0) >= LINEAR_MM:
                        _stop_after_chain(h, cfg, speed, speed, speed)
                        break
                    h.send("DRIVE", left_mm_s=speed, right_mm_s=speed)
                if sim.now > end:
                    raise BenchError(f"host-stop move at {speed} mm/s never reached {LINEAR_MM} mm")
        else:
            seq = h.send("MOVE", distance_mm=int(math.copysign(LINEAR_MM, speed)),
                         speed_mm_s=abs(speed), accel_mm_s2=0)
            done = enum_value("event", "MOVE_DONE")
            h.wait(lambda: any(e["code"] == done and e["ref_seq"] == seq for e in h.events),
                   3 * LINEAR_MM / abs(speed) + 10, f"MOVE_DONE at {speed} mm/s")
        h.settle()
        return math.hypot(b.x - x0, b.y - y0)
    finally:
        sim.close()


def turn_run(cfg: BenchConfig, speed: int, method: str, i: int) -> float:
    """One 360 degree clockwise turn at wheel speed `speed`; returns the real angle, deg."""
    sim, h = _start(cfg, i, "angular", speed, method)
    try:
        b = h.robot.body
        th0 = b.heading_total
        target_mrad = TURN_DEG * math.pi / 180 * 1000
        if method == "host-stop":  # (method "calibration" = an uncalibrated firmware turn)
            a0 = h.telemetry["angle_mrad"]
            h.send("DRIVE", left_mm_s=speed, right_mm_s=-speed)
            end = sim.now + 60
            while True:
                if h.step():
                    if abs(h.telemetry["angle_mrad"] - a0) >= target_mrad:
                        _stop_after_chain(h, cfg, speed, speed, -speed)
                        break
                    h.send("DRIVE", left_mm_s=speed, right_mm_s=-speed)
                if sim.now > end:
                    raise BenchError(f"host-stop turn at {speed} mm/s never reached {TURN_DEG} deg")
        else:
            seq = h.send("TURN", angle_mrad=-int(round(target_mrad)), speed_mm_s=speed, accel_mm_s2=0)
            done = enum_value("event", "TURN_DONE")
            h.wait(lambda: any(e["code"] == done and e["ref_seq"] == seq for e in h.events),
                   60, f"TURN_DONE at {speed} mm/s")
        h.settle()
        return abs(math.degrees(b.heading_total - th0))
    finally:
        sim.close()


def profile_speeds(shape: str, speed: float, duration: float = PROFILE_S, slot: float = 0.1) -> list[int]:
    """The DRIVE speed of every 100 ms slot of a rectangular or ramp profile."""
    n = int(round(duration / slot))
    if shape == "rectangular":
        return [int(round(speed))] * n
    if shape != "ramp":
        raise ValueError(f"profile shape must be 'ramp' or 'rectangular', got {shape!r}")
    vmax = min(200.0, 1.5 * speed)
    t1 = duration * (vmax - speed) / vmax
    out = []
    for k in range(n):
        t = (k + 0.5) * slot
        v = vmax * min(1.0, t / t1, (duration - t) / t1) if t1 > 0 else speed
        out.append(int(round(v)))
    return out


def profile_run(cfg: BenchConfig, speed: int, shape: str, i: int) -> float:
    sim, h = _start(cfg, i, "profile", speed, shape)
    try:
        b = h.robot.body
        x0, y0 = b.x, b.y
        t0 = sim.now
        for k, v in enumerate(profile_speeds(shape, speed)):
            h.send("DRIVE", left_mm_s=v, right_mm_s=v)
            while sim.now < t0 + (k + 1) * 0.1 - 1e-9:
                h.step()
        h.send("STOP")
        h.settle()
        return math.hypot(b.x - x0, b.y - y0)
    finally:
        sim.close()


def _row(samples: list[float], target: float) -> tuple[float, float]:
    mean = sum(samples) / len(samples)
    return mean, abs(mean - target) / target * 100.0


# The robot-physics fields fitted to Tables 1-4 (printed by the bench).
FITTED_PHYSICS = ("ground_scale", "ground_scale_reverse", "slip_k", "slip_onset_mm_s",
                  "wheelbase_ratio", "accel_up_mm_s2", "accel_down_mm_s2")


def _bar(row: tuple, mean: float, seed_mean: float) -> dict:
    bar = row_bar(row)
    return {"bar": round(bar, 2), "within_bar": abs(mean - seed_mean) <= bar}


def run_odometry_bench(cfg: BenchConfig, methods=METHODS, profiles: bool = True,
                       progress: Callable[[str], None] | None = None,
                       calibrate: bool = True) -> dict:
    """All experiments; returns the JSON document of `pipeless bench odometry --json`.

    calibrate: before the firmware-stop runs, calibrate WHEELBASE_UM with one measured
    360 degree turn (calibrate_wheelbase), as on a real robot; False = factory default."""
    tick = progress or (lambda label: None)
    out: dict = {"linear": [], "angular": [], "profile": [],
                 "runs": cfg.runs, "seed": cfg.seed, "firmware": cfg.firmware}
    if calibrate and "firmware-stop" in methods:
        scale, reverse, slip = calibrate_ground(cfg)
        for _ in range(3):
            tick("calibration drives")
        cfg = replace(cfg, odom_scale_ppm=scale, odom_reverse_ppm=reverse, odom_slip_ppm=slip)
        cfg = replace(cfg, wheelbase_um=calibrate_wheelbase(cfg))
        tick("calibration turn")
    out["physics"] = {k: getattr(cfg.params, k) for k in FITTED_PHYSICS}
    out["chain_2015"] = {"poll_s": POLL_S, "radio_latency_s": cfg.radio.latency_s,
                         "radio_jitter_s": cfg.radio.jitter_s,
                         "stop_delay_s": cfg.chain.stop_delay_s}
    out["firmware_stop_wheelbase_um"] = cfg.wheelbase_um
    out["firmware_stop_calibration"] = {"WHEELBASE_UM": cfg.wheelbase_um,
                                        "ODOM_SCALE_PPM": cfg.odom_scale_ppm,
                                        "ODOM_REVERSE_PPM": cfg.odom_reverse_ppm,
                                        "ODOM_SLIP_PPM": cfg.odom_slip_ppm}
    for method in methods:
        for speed in SEED_LINEAR:
            samples = []
            for i in range(cfg.runs):
                samples.append(linear_run(cfg, speed, method, i))
                tick(f"{method} {speed:+d} mm/s")
            mean, err = _row(samples, LINEAR_MM)
            s_mean, s_err = SEED_LINEAR[speed]
            row = {"speed": speed, "method": method, "mean_mm": round(mean, 1),
                   "error_pct": round(err, 2), "seed_mean_mm": s_mean,
                   "seed_error_pct": s_err, "samples_mm": [round(s, 1) for s in samples]}
            if method == "host-stop":
                row.update(_bar(("T1", speed), mean, s_mean))
            out["linear"].append(row)
    for method in methods:
        for speed in SEED_ANGULAR:
            samples = []
            for i in range(cfg.runs):
                samples.append(turn_run(cfg, speed, method, i))
                tick(f"{method} turn {speed} mm/s")
            mean, err = _row(samples, TURN_DEG)
            s_mean, s_err = SEED_ANGULAR[speed]
            row = {"speed": speed, "method": method, "direction": "clockwise",
                   "mean_deg": round(mean, 2), "error_pct": round(err, 2),
                   "seed_mean_deg": s_mean, "seed_error_pct": s_err,
                   "samples_deg": [round(s, 2) for s in samples]}
            if method == "host-stop":
                row.update(_bar(("T2", speed), mean, s_mean))
            out["angular"].append(row)
    if profiles:
        for shape in ("ramp", "rectangular"):
            for speed in (50, 100, 150, 190):
                samples = []
                for i in range(cfg.runs):
                    samples.append(profile_run(cfg, speed, shape, i))
                    tick(f"{shape} {speed} mm/s")
                target = speed * PROFILE_S
                mean, err = _row(samples, target)
                s_mean, s_err = SEED_PROFILE[(shape, speed)]
                row = {"speed": speed, "shape": shape, "mean_mm": round(mean, 1),
                       "error_pct": round(err, 2), "target_mm": target,
                       "seed_mean_mm": s_mean, "seed_error_pct": s_err}
                row.update(_bar(("T3" if shape == "ramp" else "T4", speed), mean, s_mean))
                out["profile"].append(row)
    return out


def total_runs(cfg: BenchConfig, methods=METHODS, profiles: bool = True, calibrate: bool = True) -> int:
    cal = 4 if calibrate and "firmware-stop" in methods else 0
    return cal + cfg.runs * (len(methods) * (len(SEED_LINEAR) + len(SEED_ANGULAR)) + (8 if profiles else 0))
