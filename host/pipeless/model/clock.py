"""Injected time (ARCHITECTURE rule 4).

Host components never read the wall clock or sleep. They are called with the current time
(`now`, seconds as float) by a loop that owns a Clock: in simulation a SimClock that the
plant loop advances deterministically, on hardware a WallClock paced in real time.

A simulated world served to other processes (`pipeless sim serve --time-scale K --clock
FILE`) may run up to K times faster than the wall clock; then every process of that run (the
master, vehicle bridges, the vision publisher) is started with `--clock FILE` and takes its
time from the functions below instead of `time`: intervals, timeouts, rates, sleeps and the
epoch stamps exchanged between processes are all in plant time, so their semantics hold
scaled (model/plant_clock.py). Without a clock file they are the real clock; the commands
refuse one for real devices.
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now(self) -> float:
        """Current time in seconds since the clock's epoch."""


class SimClock:
    """Simulated time; only `advance_to` moves it, so runs are reproducible."""

    def __init__(self, start: float = 0.0) -> None:
        self._t = float(start)

    def now(self) -> float:
        return self._t

    def advance_to(self, t: float) -> None:
        if t < self._t:
            raise ValueError(f"simulated time cannot go back: {t} < {self._t}")
        self._t = float(t)


MAX_TIME_SCALE = 20.0               # beyond this the processes' loops cannot keep up
_shared = None                      # a world's SharedClock, once use_clock_file() is called


def use_clock_file(path, create_rate: float | None = None):
    """Take this process's time from a world's clock file (model/plant_clock.py); with
    create_rate, create it (the world itself). Returns the SharedClock."""
    from .plant_clock import SharedClock

    global _shared
    if create_rate is not None and not 1.0 <= create_rate <= MAX_TIME_SCALE:
        raise ValueError(f"time scale {create_rate:g}: must be between 1 and {MAX_TIME_SCALE:g}")
    _shared = SharedClock(path, create_rate=create_rate)
    return _shared


def on_shared_clock() -> bool:
    """Whether this process reads a world's clock file: then every stamp it is given by the
    world's other processes comes from the same clock, however old it is."""
    return _shared is not None


def time_scale() -> float:
    """Plant seconds per wall second now (1 on the real clock)."""
    return 1.0 if _shared is None else _shared.now()[2]


def plant_monotonic() -> float:
    """Monotonic seconds of plant time (for intervals within one process)."""
    return time.monotonic() if _shared is None else _shared.now()[0]


def plant_epoch() -> float:
    """Epoch seconds of plant time, the stamps one process gives another (time.time() on the
    real clock; a world's clock: the same in every process that reads it)."""
    return time.time() if _shared is None else _shared.now()[1]


def plant_sleep(seconds: float) -> None:
    if seconds > 0:
        time.sleep(seconds / time_scale())


class WallClock:
    """Monotonic wall time (plant time when the process runs scaled), zero at construction;
    `sleep_until` paces a real-time loop."""

    def __init__(self) -> None:
        self._t0 = plant_monotonic()

    def now(self) -> float:
        return plant_monotonic() - self._t0

    def sleep_until(self, t: float) -> None:
        plant_sleep(t - self.now())
