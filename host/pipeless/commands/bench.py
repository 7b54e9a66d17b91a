"""`pipeless bench …`: measured speed and accuracy figures, printed or as --json.

The group lives here; each benchmark registers itself from its own module
(bench_odometry.py, bench_vision.py, bench_plan.py, bench_run.py, bench_firmware.py,
bench_vda5050.py, bench_resume.py, bench_states.py).
"""

from __future__ import annotations

import importlib

import click


@click.group()
def bench() -> None:
    """Measure the stack: odometry, vision, planning, whole runs, firmware timing."""


for _name in ("bench_odometry", "bench_vision", "bench_plan", "bench_run", "bench_firmware",
              "bench_vda5050", "bench_resume", "bench_states"):
    try:
        importlib.import_module(f"pipeless.commands.{_name}")
    except ModuleNotFoundError as _exc:
        if _exc.name != f"pipeless.commands.{_name}":
            raise

COMMANDS = [bench]
