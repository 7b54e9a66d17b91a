"""Which device the control loop waits on, and a guard that stops every AGV when a tick overruns.

One thread steps the links, the camera, the executor and the stations. `DeviceMeter` times
each call the loop makes into a device (wrap the device in `Metered`). It keeps two figures
per call: the wall time; the loop's own time — wall time minus the time the thread sat
runnable on the run queue while other processes had the CPU (Linux schedstat), i.e. CPU plus
any blocking wait, on the device or on another thread of this process; and the thread's CPU
time (blind to blocking, but untouched by other threads and processes). Own time is the
figure the overrun guard uses; the wall time is what the firmware's link watchdog sees.

`OverrunGuard` checks every tick: when the loop's own time of one tick exceeds the limit
(default 100 ms, plant file ``loop: {overrun_ms: …}``), it sends STOP to every AGV at once and
reports the device that took the most of that tick, so the run can end naming it.
"""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Callable, Iterator

from ..model.clock import time_scale

DEFAULT_OVERRUN_S = 0.100


def _runqueue_wait_s() -> Callable[[], float]:
    """A function giving this thread's total run-queue wait (s), or 0.0 where Linux's
    schedstat is not available (then the loop's time is its wall time)."""
    path = f"/proc/self/task/{threading.get_native_id()}/schedstat"
    try:
        with open(path, "rb") as fh:
            fh.read()
    except OSError:
        return lambda: 0.0

    def wait() -> float:
        with open(path, "rb") as fh:
            return int(fh.read().split()[1]) * 1e-9
    return wait


@dataclass
class CallFigures:
    calls: int = 0
    worst_own_s: float = 0.0    # the loop's own time of the slowest call
    worst_wall_s: float = 0.0
    worst_cpu_s: float = 0.0    # the thread's CPU time of the call (blind to blocking)
    total_own_s: float = 0.0


@dataclass
class DeviceMeter:
    """Per device: figures over the run, and the loop's own time within the current tick."""

    devices: dict[str, CallFigures] = field(default_factory=dict)
    tick: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._wait = _runqueue_wait_s()
        self._thread = threading.get_ident()

    def now_own(self) -> float:
        """A clock of the loop thread's own time: wall time minus run-queue wait. Every
        figure here is its differences in plant seconds (`time_scale`): on a time-scaled
        world a stall lets the AGVs drive K times as far."""
        return time.perf_counter() - (self._wait() if threading.get_ident() == self._thread else 0.0)

    @contextmanager
    def call(self, device: str) -> Iterator[None]:
        w0 = time.perf_counter()
        o0 = self.now_own()
        c0 = time.thread_time()
        try:
            yield
        finally:
            cpu = (time.thread_time() - c0) * time_scale()
            wall = (time.perf_counter() - w0) * time_scale()
            own = max(0.0, self.now_own() - o0) * time_scale()
            f = self.devices.get(device)
            if f is None:
                f = self.devices[device] = CallFigures()
            f.calls += 1
            f.total_own_s += own
            f.worst_own_s = max(f.worst_own_s, own)
            f.worst_wall_s = max(f.worst_wall_s, wall)
            f.worst_cpu_s = max(f.worst_cpu_s, cpu)
            self.tick[device] = self.tick.get(device, 0.0) + own

    def worst(self) -> tuple[str, float] | None:
        """(device, s) with the slowest single call so far (loop's own time)."""
        if not self.devices:
            return None
        name = max(self.devices, key=lambda d: self.devices[d].worst_own_s)
        return name, self.devices[name].worst_own_s

    def figures(self) -> dict[str, dict]:
        return {d: {"calls": f.calls, "worst_ms": round(1000 * f.worst_own_s, 3),
                    "worst_wall_ms": round(1000 * f.worst_wall_s, 3),
                    "worst_cpu_ms": round(1000 * f.worst_cpu_s, 3),
                    "mean_ms": round(1000 * f.total_own_s / max(1, f.calls), 4)}
                for d, f in self.devices.items()}


class Metered:
    """`inner` with every method call timed under `device` by `meter`."""

    def __init__(self, inner, meter: DeviceMeter, device: str) -> None:
        self._inner, self._meter, self._device = inner, meter, device

    def __getattr__(self, name: str):
        attr = getattr(self._inner, name)
        if not callable(attr):
            return attr
        meter, device = self._meter, self._device

        def timed(*args, **kwargs):
            with meter.call(device):
                return attr(*args, **kwargs)
        return timed


@dataclass
class Overrun:
    tick_s: float           # the loop's own time of the tick
    device: str             # the device that took most of it ("the loop itself" if none did)
    device_s: float

    def describe(self) -> str:
        return (f"a control-loop tick took {1000 * self.tick_s:.0f} ms, "
                f"{1000 * self.device_s:.0f} ms of it in {self.device}")


class OverrunGuard:
    """Call `begin()` before a tick and `end()` after its work (before any pacing sleep);
    `end` returns an Overrun (and has called `stop_all`) when the tick took longer than
    `limit_s` of the loop's own time."""

    def __init__(self, meter: DeviceMeter, stop_all: Callable[[], None],
                 limit_s: float = DEFAULT_OVERRUN_S) -> None:
        self.meter, self.stop_all, self.limit_s = meter, stop_all, float(limit_s)
        self.worst_tick_s = 0.0
        self.trips: list[Overrun] = []
        self._t0 = 0.0

    def begin(self) -> None:
        self.meter.tick.clear()
        self._t0 = self.meter.now_own()

    def end(self) -> Overrun | None:
        took = (self.meter.now_own() - self._t0) * time_scale()
        self.worst_tick_s = max(self.worst_tick_s, took)
        if took <= self.limit_s:
            return None
        tick = self.meter.tick
        device = max(tick, key=tick.get) if tick else "the loop itself"
        over = Overrun(took, device, tick.get(device, took))
        self.trips.append(over)
        self.stop_all()
        return over
