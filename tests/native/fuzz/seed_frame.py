"""Write the golden vectors' frames as a libFuzzer seed corpus: seed_frame.py OUT_DIR (the seed corpus of fuzz_frame)."""

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
out = Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)
for fname, key in (("good.json", "frame_hex"), ("bad.json", "stream_hex")):
    for v in json.loads((ROOT / "protocol" / "vectors" / fname).read_text())["vectors"]:
        (out / f"{fname[:-5]}_{v['name']}").write_bytes(bytes.fromhex(v[key]))
