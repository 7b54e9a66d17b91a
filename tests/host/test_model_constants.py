"""Constants the host shares with the firmware or between stages are defined once and agree."""

from __future__ import annotations

import re
from pathlib import Path

from pipeless.control import FollowerConfig
from pipeless.control.estimator import EstimatorConfig
from pipeless.control.limits import WheelLimiter
from pipeless.model.create import (HANDOVER_HEADING_TOL_DEG, HANDOVER_POS_TOL_MM, WHEELBASE_MM,
                                   handover_tolerance_text, wheelbase_mm)
from pipeless.model.plant import CREATE_RADIUS_MM
from pipeless.sim.params import CreateParams

REPO = Path(__file__).resolve().parents[2]


def _define(header: str, name: str) -> float:
    text = (REPO / "firmware" / "src" / header).read_text()
    m = re.search(rf"^#define\s+{name}\s+([0-9.]+)f?\s*$", text, re.M)
    assert m, f"{header} has no #define {name}"
    return float(m.group(1))


def test_wheelbase_is_the_firmware_s():
    assert WHEELBASE_MM["create1"] == _define("pl_odom.h", "PL_ODOM_CREATE1_OI_WHEELBASE_MM")
    assert WHEELBASE_MM["create2"] == _define("pl_odom.h", "PL_ODOM_CREATE2_WHEELBASE_MM")


def test_every_stage_uses_the_one_wheelbase():
    assert wheelbase_mm("create2") == WHEELBASE_MM["create2"]
    assert wheelbase_mm("no such model") == WHEELBASE_MM["create1"]
    assert WheelLimiter().wheelbase_mm == EstimatorConfig().wheelbase_mm == WHEELBASE_MM["create1"]
    assert CreateParams().wheelbase_mm == WHEELBASE_MM["create1"]
    assert CreateParams().with_model(2).wheelbase_mm == WHEELBASE_MM["create2"]
    assert CreateParams().radius_mm == CREATE_RADIUS_MM


def test_handover_tolerance_is_read_from_one_place():
    cfg = FollowerConfig()
    assert cfg.pos_tol_mm == HANDOVER_POS_TOL_MM
    assert abs(cfg.heading_tol_rad * 180.0 / 3.141592653589793 - HANDOVER_HEADING_TOL_DEG) < 1e-12
    assert handover_tolerance_text() == "10 mm / 1°"
