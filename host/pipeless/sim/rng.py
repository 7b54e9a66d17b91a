"""Deterministic random streams: one independent `random.Random` per (seed, purpose).

Python's hash() of a str changes per process, so sub-seeds come from SHA-256 instead;
the same seed therefore gives the same run on every machine and in every process.
"""

from __future__ import annotations

import hashlib
import random


def substream(seed: int, *names: object) -> random.Random:
    """An RNG for one purpose (e.g. substream(seed, "radio", "agv1", "up"))."""
    key = repr((int(seed),) + tuple(str(n) for n in names)).encode()
    return random.Random(int.from_bytes(hashlib.sha256(key).digest()[:8], "big"))
