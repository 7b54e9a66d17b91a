"""The AVR hardware watchdog, on the real Mega image under simavr with a simulated Create.

The test image (`make firmware-hangtest`, build/firmware-hangtest/pipeless.elf) is the
production sketch built with PL_TEST_HANG_AFTER_DRIVING_MS=500: its loop() hangs for good
once the wheels have been driven 500 ms, interrupts still running, as a firmware bug would.
Only the watchdog can stop the robot then (the link watchdog lives in that loop). Ground
truth is the simulated Create: what its OI was told and what its wheels really do.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from pipeless.session import open_session
from pipeless.sim.avr import attach_measurements

REPO_ROOT = Path(__file__).resolve().parents[3]
HANG_ELF = REPO_ROOT / "build" / "firmware-hangtest" / "pipeless.elf"
WDT_PERIOD_S = 0.120        # the sketch's PL_WDT_PERIOD (WDTO_120MS)
WDRF = 0x08                 # MCUSR: the last reset was the watchdog's
BOOT_S = 0.060              # reset to the OI's Start byte: C start-up, setup(), first step


@pytest.fixture
def hang_image(monkeypatch):
    if not HANG_ELF.exists():
        pytest.fail(f"{HANG_ELF} is missing: run `make avrsim` (it builds firmware-hangtest)")
    monkeypatch.setenv("PIPELESS_AVR_ELF", str(HANG_ELF))


def test_a_hung_loop_is_reset_with_the_wheels_stopped(hang_image):
    with open_session(["sim://agv1"], firmware="avr") as s:
        c = s.client()
        robot, fw = s.sim.robots["agv1"], attach_measurements(s.sim, "agv1", log_bytes=False)
        start = robot.pose
        move = c.move(1000, 100)          # 10 s of driving, if nothing stopped it
        loops, t_hang, t_cmd_zero, t_still, driven = fw.stats().loop_count, None, None, None, False
        while s.now < 4.0:
            s.tick()
            n = fw.stats().loop_count
            if n == loops and driven and t_hang is None:
                t_hang = s.now - s.dt     # loop() entered no more since the last tick
            loops = n
            cmd_l, cmd_r = robot.commanded_wheels
            if cmd_l or cmd_r:
                driven = True
            elif driven and t_cmd_zero is None:
                t_cmd_zero = s.now
            if t_cmd_zero is not None and t_still is None and robot.wheel_speeds == (0.0, 0.0):
                t_still = s.now
        assert driven and t_hang is not None, "the test image never hung"
        print(f"hung at {t_hang:.3f} s, OI told to stop at {t_cmd_zero} s, wheels still at {t_still} s")
        assert t_cmd_zero is not None, "the wheels were never told to stop: the watchdog did not reset the MCU"
        # The watchdog period, the boot, the OI's Start byte on the wire (and one tick).
        assert t_cmd_zero - t_hang <= WDT_PERIOD_S * 1.1 + BOOT_S + 2 * s.dt, (t_hang, t_cmd_zero)
        assert t_still is not None and t_still - t_cmd_zero < 0.8, (t_cmd_zero, t_still)
        assert move.finished and not move.ok, move.as_dict()
        # The firmware is back and answering, and says why it restarted.
        boots = [e for e in c.events if e.name == "BOOT"]
        assert boots and boots[-1].detail & WDRF, [(e.name, e.detail) for e in c.events]
        assert c.connected, c.error
        assert s.execute(c.get_param("WATCHDOG_MS"), 2.0).value == 250
        assert robot.wheel_speeds == (0.0, 0.0)
        # It stood still from then on: well short of the 1000 mm it was sent.
        travelled = math.hypot(robot.pose.x - start.x, robot.pose.y - start.y)
        assert travelled < 150.0, travelled


def test_a_healthy_loop_keeps_the_watchdog_quiet():
    """The production image feeds the watchdog on every pass: a move, a turn and the polls
    in between never reset it."""
    with open_session(["sim://agv1"], firmware="avr") as s:
        c = s.client()
        s.execute(c.move(300, 150), 10.0)
        s.execute(c.turn(1.57, 100), 10.0)
        s.run_for(1.0)
        assert [e for e in c.events if e.name == "BOOT" and e.detail & WDRF] == []
        assert not c.warnings, c.warnings
