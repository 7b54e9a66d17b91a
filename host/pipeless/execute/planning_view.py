"""The executor's plant view; it lives in the planning package (planning/view.py) so that
`pipeless plan`, `bench plan` and `pipeless run` all plan on the same plant."""

from __future__ import annotations

from ..planning.view import GUARD_HALF_MM, GUARD_OUTSIDE_MM, GUARD_STEP_MM, MOUTH_MM, planning_plant, tape_guards

__all__ = ["GUARD_HALF_MM", "GUARD_OUTSIDE_MM", "GUARD_STEP_MM", "MOUTH_MM", "planning_plant", "tape_guards"]
