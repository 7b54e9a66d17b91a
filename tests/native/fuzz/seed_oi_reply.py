"""Seed corpus for fuzz_oi_reply: well-formed OI replies (both paths) and a boot banner.

Usage: seed_oi_reply.py OUT_DIR   (called by mk/fuzz.mk)
"""
import sys
from pathlib import Path

FULL_C1 = [7, 19, 20, 21, 22, 23, 24, 25, 26, 28, 29, 30, 31, 35]
FULL_C2 = [7, 43, 44, 21, 22, 23, 24, 25, 26, 28, 29, 30, 31, 35]
SIZES = {7: 1, 19: 2, 20: 2, 21: 1, 22: 2, 23: 2, 24: 1, 25: 2, 26: 2, 28: 2, 29: 2, 30: 2,
         31: 2, 35: 1, 43: 2, 44: 2}


def reply(ids):
    vals = {7: 0, 19: 40, 20: 0xFFFD, 21: 0, 22: 15200, 23: 0xFDA8, 24: 28, 25: 3000,
            26: 3500, 28: 2200, 29: 2200, 30: 250, 31: 2200, 35: 2, 43: 65530, 44: 12}
    out = b""
    for i in ids:
        v = vals[i]
        out += bytes([v & 0xFF]) if SIZES[i] == 1 else v.to_bytes(2, "big")
    return out


def main() -> None:
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    for name, ids in (("c1", FULL_C1), ("c2", FULL_C2)):
        # decode path: mode 0, count, ids as offsets from 7, reply
        (out / f"decode_{name}").write_bytes(bytes([0, len(ids)] + [i - 7 for i in ids]) + reply(ids))
    step = bytes([0xF5, 20])
    banner = b"bl-start\r\nSTR730\r\nr3_robot/tags/release-3.4.1:6058 CLEAN\r\n"
    (out / "core_c1").write_bytes(bytes([1]) + step + reply(FULL_C1) + step * 10 + reply(FULL_C1))
    (out / "core_c2_banner").write_bytes(bytes([3]) + banner + step * 3 + reply(FULL_C2))


if __name__ == "__main__":
    main()
