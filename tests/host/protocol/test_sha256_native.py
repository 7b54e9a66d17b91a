"""The firmware's SHA-256 and HMAC-SHA256 (firmware/src/pl_sha256.c, compiled into the SIL
library) against Python's hashlib/hmac on random keys and messages of every length a
frame can have and beyond, fed in random pieces."""

from __future__ import annotations

import ctypes
import hashlib
import hmac
import random

from pipeless.sim.firmware import library_path


class _Sha(ctypes.Structure):
    _fields_ = [("h", ctypes.c_uint32 * 8), ("count_lo", ctypes.c_uint32),
                ("count_hi", ctypes.c_uint32), ("buf", ctypes.c_uint8 * 64),
                ("n", ctypes.c_uint8)]


LIB = ctypes.CDLL(str(library_path("sil")))


def c_hmac(key: bytes, data: bytes, n: int = 32) -> bytes:
    out = (ctypes.c_uint8 * 32)()
    LIB.pl_hmac_sha256(key, ctypes.c_size_t(len(key)), data, ctypes.c_size_t(len(data)), out,
                       ctypes.c_uint8(n))
    return bytes(out)[:n]


def c_sha_pieces(data: bytes, rng: random.Random) -> bytes:
    s = _Sha()
    out = (ctypes.c_uint8 * 32)()
    LIB.pl_sha256_init(ctypes.byref(s))
    i = 0
    while i < len(data):
        n = rng.randint(0, 70)
        piece = data[i:i + n]
        LIB.pl_sha256_update(ctypes.byref(s), piece, ctypes.c_size_t(len(piece)))
        i += n
    LIB.pl_sha256_final(ctypes.byref(s), out)
    return bytes(out)


def test_hmac_matches_hashlib_on_random_inputs():
    rng = random.Random(20150415)
    for i in range(3000):
        key = rng.randbytes(rng.choice((32, 32, 1, 20, 63, 64, 65, 131, rng.randint(0, 200))))
        data = rng.randbytes(i % 300 if i < 600 else rng.randint(0, 1000))
        n = rng.randint(1, 32)
        assert c_hmac(key, data, n) == hmac.new(key, data, hashlib.sha256).digest()[:n], \
            (key.hex(), data.hex(), n)


def test_sha256_matches_hashlib_in_random_pieces():
    rng = random.Random(7)
    for length in list(range(0, 200)) + [rng.randint(200, 5000) for _ in range(50)]:
        data = rng.randbytes(length)
        assert c_sha_pieces(data, rng) == hashlib.sha256(data).digest(), length
