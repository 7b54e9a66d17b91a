"""The clock of a time-scaled simulated world, shared by every process of one run.

`pipeless sim serve --time-scale K --clock FILE` runs its world up to K times faster than
the wall clock and publishes its time in FILE; every other process of that run (the master,
the vehicle bridges, the vision publisher) is started with `--clock FILE` and reads plant
time from it. The world lowers its rate when it or its camera falls behind (a busy machine)
and raises it again up to K, so a loaded host slows the whole plant down together instead
of letting one process see the others late.

FILE is a small memory-mapped record, written only by the world, read by all (the
processes are on one machine: the commands refuse the clock for any device not on
loopback): a sequence number (odd while the world rewrites it) and the anchor of the
current rate — the system's monotonic clock then, the plant's monotonic and epoch time then,
and the rate. Plant time is anchor + rate × (monotonic − anchor): continuous across rate
changes, and the same in every process at the same instant.
"""

from __future__ import annotations

import mmap
import os
import struct
import time
from pathlib import Path

_FORMAT = "<8sQdddd"        # magic, sequence, mono anchor, plant anchor, epoch anchor, rate
_MAGIC = b"PLCLOCK1"
SIZE = struct.calcsize(_FORMAT)


class ClockFileError(ValueError):
    """A --clock file that is missing or is not a world's clock."""


class SharedClock:
    """Reads (and, for the world, writes) the plant clock in a clock file."""

    def __init__(self, path: str | Path, *, create_rate: float | None = None,
                 epoch: float | None = None) -> None:
        """Open the clock at path; create_rate: create it (the world), running at that
        rate from plant time 0 and epoch `epoch` (default: now)."""
        self.path = Path(path)
        writer = create_rate is not None
        try:
            fd = os.open(self.path, (os.O_RDWR | os.O_CREAT | os.O_TRUNC) if writer else os.O_RDONLY,
                         0o644)
        except OSError as exc:
            raise ClockFileError(f"clock file {path}: {exc.strerror or exc}") from None
        try:
            if writer:
                os.ftruncate(fd, SIZE)
            elif os.fstat(fd).st_size != SIZE:
                raise ClockFileError(f"clock file {path}: not a clock written by `pipeless sim serve "
                                     f"--clock` ({os.fstat(fd).st_size} bytes)")
            self._map = mmap.mmap(fd, SIZE, access=mmap.ACCESS_WRITE if writer else mmap.ACCESS_READ)
        finally:
            os.close(fd)
        self._seq = 0
        if writer:
            self._write(time.monotonic(), 0.0, time.time() if epoch is None else epoch, create_rate)
        elif self._read()[0] != _MAGIC:
            raise ClockFileError(f"clock file {path}: not a clock written by `pipeless sim serve --clock`")

    def _write(self, mono: float, plant: float, epoch: float, rate: float) -> None:
        self._seq += 1                     # odd: readers retry while the record changes
        struct.pack_into(_FORMAT, self._map, 0, _MAGIC, self._seq, mono, plant, epoch, rate)
        self._seq += 1
        struct.pack_into(_FORMAT, self._map, 0, _MAGIC, self._seq, mono, plant, epoch, rate)

    def _read(self) -> tuple:
        while True:
            rec = struct.unpack_from(_FORMAT, self._map, 0)
            if rec[1] % 2 == 0 and struct.unpack_from("<8sQ", self._map, 0)[1] == rec[1]:
                return rec
            time.sleep(0)

    def now(self) -> tuple[float, float, float]:
        """(plant monotonic s, plant epoch s, rate) at this instant."""
        _m, _s, mono, plant, epoch, rate = self._read()
        d = rate * (time.monotonic() - mono)
        return plant + d, epoch + d, rate

    def set_rate(self, rate: float) -> None:
        """The world only: run at `rate` from now on (time stays continuous)."""
        plant, epoch, _ = self.now()
        self._write(time.monotonic(), plant, epoch, float(rate))

    def close(self) -> None:
        self._map.close()
