"""The simulated plant: byte-level Creates, radio links and the real firmware in the loop.

Public API (everything else in this package is internal):

    from pipeless.sim import SimPlant, RadioParams
    sim = SimPlant(plant, seed=0, firmware="sil", radio=None, agvs=None)
        plant     pipeless.model.plant.Plant (load_plant())
        seed      same seed -> byte-identical run (no threads, no wall clock)
        firmware  "sil" (build/libpipeless_sil.so, `make sil`), "avr"
                  (build/libpipeless_avrsim.so) or a path to a library with the ABI of
                  firmware/sil/pipeless_fw_abi.h; one private instance per AGV
        radio     RadioParams(latency_s, jitter_s, loss, baud=57600, packet_timeout_s)
        agvs      names to simulate; None = every AGV of the plant
        create_params  optional {name: CreateParams} to override a robot's physics
                  (default: params.py's fitted Create 1 / Create 2 values per plant model)
        env       PIPELESS_FW_SIL / PIPELESS_FW_AVR override the library path of a
                  target; PIPELESS_AVR_ELF the image the avr target loads
    sim.clock                  SimClock (pipeless.model.clock); sim.now is sim.clock.now()
    sim.transport(name)        Transport (pipeless.link.base): host end of that AGV's
                               radio; write() queues toward the radio model, read()
                               returns what has arrived by sim.now
    sim.step(dt=0.005)         advance world, every Create, every firmware, the radio
    sim.advance_to(t)          step until sim.now == t
    sim.robots[name]           .pose (Pose, ground truth, mm/rad), .battery_pct (settable),
                               .bumper (bool), .bump_bits, .docked_at (station or None),
                               .wheel_speeds (left, right mm/s), .commanded_wheels
                               (what the OI was last told, mm/s), .oi_mode (0..3)
    sim.ground_truth()         {name: Pose}
    sim.firmware(name)         the Firmware (ctypes) instance of that AGV
    sim.faults                 .radio_loss(name, p, direction="both"|"up"|"down")
                               .radio_latency(name, s, direction) .radio_jitter(name, s, direction)
                               .kill_link(name) .restore_link(name)
                               .latency_spike(name, seconds, extra)
                               .wheel_drop(name, dropped=True, wheels="both"|"left"|"right"|"caster")
                               .oi_garbage(name, bytes) .oi_boot_text(name) .oi_reset(name)
    sim.close()                free the firmware instances

Errors: SimError (bad use), FirmwareError (library missing/incompatible; says how to build).

Model summary (details in the modules):
  * oi_device.py  the OI byte protocol: modes Off/Passive/Safe/Full, Safe reflexes,
    137/145/146 drive, 142/149/148 sensors with group packets 0-6 (Create 2: 100-107),
    big-endian, deltas 19/20 truncated on read and saturated, Create 2 counts 43/44.
  * body.py       wheel servo (first order, accel-limited up/down), per-wheel scale error,
    slip, OU slip noise, 2.5 ms kinematics (one exact arc step
    while the wheels are steady), 15 ms sensor tick with a random phase per robot,
    battery drain/charge.
  * params.py     every physical number; the odometry ones are fitted to Tables 1-4 of Garza et al.,
                  Advanced AGV Drive Control in a Pipeless Plant, group project report, TU
                  Dortmund, April 2015 (odometry_bench.py says how; odometry_fit.py re-runs the fit).
  * speed.py      `python -m pipeless.sim.speed`: sim seconds per wall/CPU second, radio use.
  * world.py      tape under the cliff sensors -> signals 0..4095 (floor ~2200, tape ~250,
    CLIFF_THRESHOLD 600 separates them), end stops and other robots press the bumper and
    stop the body, chargers (stations of type `charging`) charge a robot standing at
    their docked pose (Passive or Full mode; Safe mode drops to Passive on charger power,
    as the OI specifies, and then charges).
    Cliff sensors (forward, left) mm: left (77.5, 134.2), front-left (147.4, 47.9),
    front-right (147.4, -47.9), right (77.5, -134.2): with the default tape offset of
    160 mm and 19 mm tape, a robot centred in its lane has its side sensors 16 mm
    inside the tapes; drifting 16..35 mm sideways puts one side sensor on its tape.
  * lines.py      OI UART and XBee radio: baud-rate limited, latency/jitter/loss per frame.
  * firmware.py   ctypes loader of the firmware ABI.
"""

from .firmware import FirmwareError
from .params import CreateParams, RadioParams
from .plant_sim import SimError, SimPlant, SimRobot, SimTransport

__all__ = ["SimPlant", "SimRobot", "SimTransport", "RadioParams", "CreateParams", "SimError",
           "FirmwareError"]
