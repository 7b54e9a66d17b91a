"""Seed corpus of fuzz_frame: the golden vectors' frames, one file each.

    seed_frame.py OUT_DIR      (called by mk/fuzz.mk)
"""

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
VECTORS = ROOT / "protocol" / "vectors"

out = Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)
for fname, key in (("good.json", "frame_hex"), ("bad.json", "stream_hex")):
    vectors = json.loads((VECTORS / fname).read_text(encoding="utf-8"))["vectors"]
    for v in vectors:
        (out / f"{fname[:-5]}_{v['name']}").write_bytes(bytes.fromhex(v[key]))
