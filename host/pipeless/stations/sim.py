"""The `sim` station driver: the stations inside the simulator.

Each device operation takes its nominal time (from the plant file's `times:`, carried in
DeviceOp.duration_s) on the injected clock. Faults can be injected per device, so the host's
timeouts and error paths are exercised without hardware:

* ``"fail"``      the PLC rejects the command at once (e.g. a tripped motor guard);
* ``"stuck"``     the device never reports completion (the host's timeout must catch it);
* ``"slow:F"``    the device takes F times its nominal time (F a float, e.g. ``slow:1.5``).

Faults can be given per device number or ``"*"`` for every device, and changed at any time
through `faults` (e.g. by a test or by `sim.faults`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .base import DONE, RUNNING, DeviceOp, OpResult, OpStatus, StationDriver, StationError, device_name


@dataclass
class _Running:
    op: DeviceOp
    started: float
    ends: float | None  # None = never (stuck)
    result: OpResult | None = None


@dataclass
class SimStationDriver(StationDriver):
    faults: dict = field(default_factory=dict)
    name: str = "sim"
    log: list = field(default_factory=list)  # (now, device, action, arg1, arg2) per command

    def __post_init__(self) -> None:
        self._ops: dict[int, _Running] = {}
        self._next = 1
        for key, fault in self.faults.items():
            _parse_fault(key, fault)  # validate early, with a clear message

    def start(self, op: DeviceOp, now: float) -> int:
        handle = self._next
        self._next += 1
        self.log.append((now, op.device, op.action, op.arg1, op.arg2))
        fault = self.faults.get(op.device, self.faults.get("*"))
        kind, factor = _parse_fault(op.device, fault)
        run = _Running(op, now, now + op.duration_s * factor)
        if kind == "fail":
            run.result = OpResult(OpStatus.FAILED,
                                  f"PLC rejected {op.describe()}: {device_name(op.device)} fault (injected)")
        elif kind == "stuck":
            run.ends = None
        self._ops[handle] = run
        return handle

    def poll(self, handle: int, now: float) -> OpResult:
        run = self._ops.get(handle)
        if run is None:
            raise StationError(f"sim station driver: unknown operation handle {handle}")
        if run.result is None and run.ends is not None and now >= run.ends - 1e-9:
            run.result = DONE
        return run.result or RUNNING


def _parse_fault(key, fault) -> tuple[str | None, float]:
    if fault is None:
        return None, 1.0
    if fault in ("fail", "stuck"):
        return fault, 1.0
    if isinstance(fault, str) and fault.startswith("slow:"):
        try:
            factor = float(fault[5:])
        except ValueError:
            factor = -1.0
        if factor > 0:
            return "slow", factor
    raise StationError(f"station fault for device {key}: {fault!r} is not fail, stuck or slow:FACTOR")
