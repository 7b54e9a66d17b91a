"""The 2015 report is cited in full wherever the repository refers to it, so that a reader of
any one file (a plant file copied into a lab, a module read alone) can find the source."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
CITATION = ("Garza et al., Advanced AGV Drive Control in a Pipeless Plant, group project report, "
            "TU Dortmund, April 2015")
# A reference to the report: "2015 report", or a section/table of "the report" by number.
REFERENCE = re.compile(r"2015 report|the report(?:'s)? (?:§|table|chapter|figure)", re.IGNORECASE)
SOURCES = ("host", "firmware", "examples", "tests", "protocol", "mk")
SUFFIXES = {".py", ".yaml", ".yml", ".c", ".h", ".md", ".mk", ".js", ".html", ".toml", ".ini"}


def _collapsed(text: str) -> str:
    # A citation may wrap over comment or docstring lines.
    return re.sub(r"[\s#*/]+", " ", text)


def _uncited(root: Path) -> list[str]:
    files = [p for d in SOURCES if (root / d).is_dir() for p in (root / d).rglob("*")]
    files += list(root.glob("*.md"))
    bad = []
    for p in files:
        if p.suffix not in SUFFIXES or not p.is_file() or ".venv" in p.parts or p.name == Path(__file__).name:
            continue
        text = p.read_text(errors="replace")
        m = REFERENCE.search(text)
        if m and CITATION not in _collapsed(text):
            line = text.count("\n", 0, m.start()) + 1
            bad.append(f"{p.relative_to(root)}:{line}: {m.group(0)!r} without the full citation")
    return bad


def test_every_file_that_refers_to_the_2015_report_cites_it_in_full():
    assert _uncited(REPO) == []


def test_the_check_finds_a_bare_reference(tmp_path):
    (tmp_path / "examples").mkdir()
    (tmp_path / "examples" / "p.yaml").write_text("limits:\n  speed_mm_s: 200  # spills (2015 report §3.6)\n")
    (tmp_path / "examples" / "ok.yaml").write_text(
        "# (Garza et al., Advanced AGV Drive Control in a Pipeless Plant,\n#  group project report, TU Dortmund,"
        " April 2015, §3.6)\n# as the 2015 report says\n")
    assert _uncited(tmp_path) == ["examples/p.yaml:2: '2015 report' without the full citation"]
