"""Expose a transport's far end on a pseudo-terminal, in real time.

`pipeless sim serve --pty` uses this to put one simulated AGV behind /dev/pts/N, so the
serial transport (or minicom, or any other program) talks to it exactly as to a robot on a
USB serial adapter. This is one of the few places allowed its own real-time loop.
"""

from __future__ import annotations

import errno
import os
import select
import termios
import time
import tty
from typing import Callable

from ..model.clock import plant_monotonic
from .base import Transport


class PtyBridge:
    """A raw pty pair: programs open `path`; bytes cross to/from `transport` on `pump()`."""

    def __init__(self) -> None:
        self.master, self._slave = os.openpty()
        # Raw mode: no echo, no CR/LF translation, no XON/XOFF; 0x00 and 0x0A pass untouched.
        tty.setraw(self._slave, termios.TCSANOW)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self._slave)
        self.bytes_to_agv = 0
        self.bytes_from_agv = 0
        self.dropped_from_agv = 0   # nobody reading and the pty buffer full: a real line loses them too

    def pump(self, transport: Transport) -> None:
        """Move whatever is waiting in each direction, without blocking."""
        while True:
            try:
                data = os.read(self.master, 4096)
            except BlockingIOError:
                break
            except OSError as exc:
                if exc.errno == errno.EIO:   # no client has the slave open; nothing to read
                    break
                raise
            if not data:
                break
            self.bytes_to_agv += len(data)
            transport.write(data)
        out = transport.read()
        if out:
            try:
                n = os.write(self.master, out)
            except BlockingIOError:
                n = 0
            self.bytes_from_agv += n
            self.dropped_from_agv += len(out) - n

    def wait_readable(self, timeout: float) -> None:
        select.select([self.master], [], [], max(0.0, timeout))

    def close(self) -> None:
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> "PtyBridge":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def run_realtime(bridge: PtyBridge, transport: Transport, advance_to: Callable[[float], None],
                 *, duration: float | None = None, tick: float = 0.002,
                 should_stop: Callable[[], bool] = lambda: False) -> float:
    """Pump the bridge and advance the simulation to wall time until `duration` or stop.

    Returns the wall seconds served. If the simulation is slower than real time it simply
    falls behind for a tick and catches up; time never runs backwards.
    """
    t0 = plant_monotonic()
    while True:
        now = plant_monotonic() - t0
        if (duration is not None and now >= duration) or should_stop():
            return now
        bridge.pump(transport)      # host bytes in before the step, so they arrive in it
        advance_to(now)
        bridge.pump(transport)      # and the AGV's answers out at once
        bridge.wait_readable(tick)
