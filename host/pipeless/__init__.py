"""pipeless: host control stack for a miniature pipeless plant of iRobot Create AGVs.

One folder per stage of the data flow, each with a small public surface:
protocol, link, agv, vision, planning, control, execute, stations, sim, report.
`pipeless.cli` only parses arguments and calls those.
"""

from pathlib import Path

__version__ = "0.1.0"

# The repository root, for locating protocol/, calibration/, examples/ and build/ when the
# package is installed editable from a checkout (the supported way, see the Makefile).
REPO_ROOT = Path(__file__).resolve().parents[2]
