"""Physical and noise parameters of the simulated Create and radio.

Every number here is a plain default that `SimPlant` copies per robot (with per-robot
random draws where a field says so). The odometry/dynamics values marked "fitted" are
fitted jointly to Tables 1-4 of Garza et al., Advanced AGV Drive Control in a Pipeless Plant, group
project report, TU Dortmund, April 2015 (host-stop moves and turns, open-loop 10 s
ramp and rectangular drives), with the 2015 measurement chain modelled apart
(odometry_bench.Chain2015); `pipeless.sim.odometry_bench` says which rows bound each
value, `python -m pipeless.sim.odometry_fit` re-runs the fit and its cross-validation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from ..model.create import CLIFF_SENSORS_MM, CLIFF_SPOT_RADIUS_MM, WHEELBASE_MM
from ..model.plant import CREATE_RADIUS_MM


@dataclass(frozen=True)
class RadioParams:
    """One XBee link; applies to both directions unless a fault overrides one of them.

    latency_s: air + module latency of a frame (after its bytes have been clocked out).
    jitter_s: uniform extra delay 0..jitter_s per frame (order is always preserved).
    loss: probability that a whole frame (bytes up to and including a 0x00 delimiter)
    is lost. baud: UART rate at both ends; it limits the byte rate.
    packet_timeout_s: bytes not ended by 0x00 (garbage, text) leave after this idle time.
    """

    latency_s: float = 0.012
    jitter_s: float = 0.004
    loss: float = 0.0
    baud: int = 57600
    packet_timeout_s: float = 0.003


@dataclass(frozen=True)
class CreateParams:
    """One simulated iRobot Create (model 1 = Create 1 / OI v2, 2 = Create 2).

    Units: mm, mm/s, mm/s^2, s, mA, mAh, mV.
    """

    model: int = 1
    radius_mm: float = CREATE_RADIUS_MM      # 330 mm disc
    wheelbase_mm: float = WHEELBASE_MM["create1"]  # the Create's own constant (angle packet 20)
    # Wheel-servo dynamics: the commanded wheel speed is tracked by a first-order response
    # whose rate of change is limited, separately when speeding up and when braking. The
    # speed-up limit is the Create's own: a step in the drive command is not passed to the
    # motors as a step (fitted: it is what the rectangles of Table 4 lose against the ramps
    # of Table 3). The braking limit is what the rectangle gets back at its full-speed stop
    # and the host-stop moves of Table 1 coast (fitted: the ramps of Table 3 end slowly, so
    # only the rectangles and Table 1 see it). The firmware's wheel model (pl_wheel.h) has
    # the same tau and rounder limits (200 / 900 mm/s^2): it predicts a stop's coast from
    # its moves' slow final approach, where braking is first order (tau * v) at either
    # limit, and the Create 1 fusion clamps each prediction to within a unit of the reading.
    tau_s: float = 0.09                      # not fitted (firmware pl_wheel.h uses it)
    accel_up_mm_s2: float = 195.0            # fitted
    accel_down_mm_s2: float = 1750.0         # fitted
    # Create 2 quantises commanded wheel speeds to steps of about 28.5 mm/s.
    speed_step_mm_s: float = 0.0
    # The servo settles this much below the commanded wheel speed (P-control error).
    servo_deficit_mm_s: float = 0.0          # not fitted (firmware pl_wheel.h uses it)
    # Odometry/ground mismatch, invisible to the encoders (fitted to Tables 1-4, see
    # odometry_bench; the firmware corrects it with the ODOM_* calibration params):
    #  ground travel of a wheel = encoder travel * ground_scale (* ground_scale_reverse
    #      backwards) * (1 - slip_k * max(0, |v| - slip_onset_mm_s)^2)  (slip at speed)
    ground_scale: float = 1.0045             # fitted
    ground_scale_reverse: float = 0.9994     # fitted: extra factor while a wheel turns backwards
    slip_onset_mm_s: float = 80.0            # chosen (firmware pl_wheel.h uses it)
    slip_k: float = 1.67e-06                 # fitted, per (mm/s)^2
    wheelbase_ratio: float = 0.96862         # fitted: real effective wheelbase / wheelbase_mm
    wheel_scale_sigma: float = 0.002         # per-wheel scale error, drawn once per robot
    slip_noise_sigma: float = 0.01           # relative OU slip noise on ground speed
    slip_noise_tau_s: float = 0.5
    sensor_period_s: float = 0.015           # the Create refreshes its sensors every 15 ms
    encoder_mm_per_count: float = 68.0 * math.pi / (32 * 25)   # Create 1: 0.267 mm
    # Cliff sensors: (forward, left) offsets in mm of left, front-left, front-right, right.
    cliff_positions: tuple[tuple[float, float], ...] = CLIFF_SENSORS_MM
    cliff_spot_radius_mm: float = CLIFF_SPOT_RADIUS_MM
    cliff_floor_signal: int = 2200           # light floor
    cliff_tape_signal: int = 250             # black tape (below CLIFF_THRESHOLD 600)
    cliff_noise: int = 25
    cliff_flag_below: int = 700              # the Create's own cliff flags (packets 9-12)
    # Battery: NiMH 14.4 V nominal.
    capacity_mah: float = 3500.0
    initial_pct: float = 95.0
    idle_current_ma: float = 180.0           # Create electronics + Arduino + XBee
    motor_current_ma_per_mm_s: float = 2.2   # per wheel, at steady speed
    accel_current_ma: float = 0.6            # per mm/s^2 of wheel acceleration
    charge_current_ma: float = 1500.0
    trickle_above_pct: float = 97.0
    internal_resistance_ohm: float = 0.15
    boot_text: bytes = b""
    boot_text_delay_s: float = 0.05

    def with_model(self, model: int) -> "CreateParams":
        """The defaults for the given Create model (1 or 2)."""
        if model == 1:
            return replace(self, model=1)
        if model == 2:
            return replace(
                self, model=2, wheelbase_mm=WHEELBASE_MM["create2"], speed_step_mm_s=28.5,
                encoder_mm_per_count=math.pi * 72.0 / 508.8,
                boot_text=CREATE2_BANNER,
            )
        raise ValueError(f"unknown Create model {model!r} (expected 1 or 2)")


CREATE2_BANNER = (
    b"bl-start\r\nSTR730\r\nbootloader id: #x47135160 6BFA\r\n"
    b"r3_robot/tags/release-3.4.1:6058 CLEAN\r\n2015-08-07-1133-L\r\n"
    b"battery-current-zero 258\r\n"
)


def create_params_for(model_name: str) -> CreateParams:
    """CreateParams for a plant file's `model` string ("create1" | "create2")."""
    names = {"create1": 1, "create2": 2}
    if model_name not in names:
        raise ValueError(f"unknown AGV model {model_name!r} (expected create1 or create2)")
    return CreateParams().with_model(names[model_name])


@dataclass
class RadioOverrides:
    """Per-direction fault settings for one link (None = use RadioParams)."""

    latency_s: float | None = None
    jitter_s: float | None = None
    loss: float | None = None
    spikes: list[tuple[float, float, float]] = field(default_factory=list)  # (t0, t1, extra)
    dead: bool = False
