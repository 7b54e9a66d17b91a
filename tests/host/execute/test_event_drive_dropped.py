"""The firmware can stop the wheels on its own (the Create leaves Safe mode on a cliff) and
the EVENT that says so can be lost on a lossy radio. The wanted speeds do not change while
the robot stands, so nothing would be sent again: AgvRuntime notices it from telemetry."""

from __future__ import annotations

from types import SimpleNamespace

from pipeless.execute.agv_runtime import AgvRuntime


class FakeClient:
    connected = True
    link_up = True
    dead = False

    def __init__(self) -> None:
        self.now = 0.0
        self.telemetry = None
        self.sent: list[tuple[int, int]] = []

    def drive(self, left, right):
        self.sent.append((left, right))
        return SimpleNamespace(finished=True, ok=True, finished_at=self.now)


def _tel(state: str, t: float):
    return SimpleNamespace(state=state, received_at=t)


def test_idle_firmware_after_an_acknowledged_drive_is_noticed():
    c = FakeClient()
    rt = AgvRuntime("agv1", 1, "create1", c)
    c.now = 10.0
    rt.drive(10.0, 50.0, 50.0)
    c.telemetry = _tel("DRIVE", 10.3)
    assert not rt.drive_dropped(10.3)
    c.telemetry = _tel("IDLE", 10.2)       # older than the grace after the ACK
    assert not rt.drive_dropped(10.2)
    c.telemetry = _tel("IDLE", 10.5)       # firmware stopped driving by itself
    assert rt.drive_dropped(10.5)
    rt.halt(10.5)                          # the executor's answer: stop, then drive again
    assert c.sent[-1] == (0, 0) and not rt.drive_dropped(10.6) and rt.stop_delivered


def test_a_standing_agv_is_not_a_dropped_drive():
    c = FakeClient()
    rt = AgvRuntime("agv1", 1, "create1", c)
    rt.halt(1.0)
    c.telemetry = _tel("IDLE", 5.0)
    assert not rt.drive_dropped(5.0)
