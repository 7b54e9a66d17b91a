"""How an AGV leaves a lane: UNDOCK when the firmware is docked (or stands against the end
stop), a reversing MOVE when it stopped half-way. The DOCKED event reaches the host before
the next telemetry frame (5 Hz) says DOCKED, so an operation that takes no time (a fill done
before a resume is skipped) used to send MOVE to a docked firmware, which refuses it."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from pipeless.execute.agv_runtime import AgvRuntime


class FakeClient:
    connected = True
    link_up = True
    dead = False

    def __init__(self, state: str, bumper: bool = False) -> None:
        self.telemetry = SimpleNamespace(state=state, bumper=bumper, received_at=0.0)
        self.calls: list[tuple[str, dict]] = []

    def undock(self, **kw):
        self.calls.append(("UNDOCK", kw))
        return SimpleNamespace(finished=False)

    def move(self, **kw):
        self.calls.append(("MOVE", kw))
        return SimpleNamespace(finished=False)


@pytest.mark.parametrize("state, bumper, docked_at, expected", [
    ("DOCKED", False, "mixer", "UNDOCK"),
    ("DOCKING", False, "mixer", "UNDOCK"),   # DOCKED event seen, telemetry one frame behind
    ("IDLE", True, "charger1", "UNDOCK"),    # booted on its charger against the end stop
    ("IDLE", False, None, "MOVE"),           # stopped half-way out of a lane
    ("IDLE", False, "mixer", "MOVE"),        # the journal says docked, the firmware is not
])
def test_back_out_picks_the_command_the_firmware_accepts(state, bumper, docked_at, expected):
    c = FakeClient(state, bumper)
    rt = AgvRuntime("agv1", 1, "create1", c)
    rt.docked_at = docked_at
    rt.back_out(750.0)
    name, kw = c.calls[-1]
    assert name == expected
    if name == "MOVE":
        assert kw["distance_mm"] == -750.0
    else:
        assert kw["distance_mm"] == 750.0
    # A straight reverse follows no tape: it goes at the plant's speed limit, not the
    # firmware's docking speed.
    assert kw["speed_mm_s"] == 200.0


def test_back_out_goes_at_the_plants_speed_limit():
    c = FakeClient("DOCKED")
    rt = AgvRuntime("agv1", 1, "create1", c, limits_speed=150.0)
    rt.docked_at = "mixer"
    rt.back_out(750.0)
    assert c.calls[-1] == ("UNDOCK", {"distance_mm": 750.0, "speed_mm_s": 150.0})
