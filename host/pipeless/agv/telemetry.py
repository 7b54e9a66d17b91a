"""The latest TELEMETRY of an AGV with its receive time and values derived from it."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

# fw_state values the robot is moving in (protocol enum fw_state).
MOVING_STATES = frozenset({"DRIVE", "MOVE", "TURN", "DOCKING", "UNDOCKING"})


@dataclass(frozen=True)
class Telemetry:
    """One TELEMETRY frame. Raw fields by attribute (t.battery_mv); derived values below."""

    fields: dict[str, Any]
    received_at: float          # host time (clock.now()) when it was decoded
    seq: int = 0
    state: str = "?"            # fw_state by name, e.g. "IDLE"
    extra: dict[str, Any] = field(default_factory=dict)

    def __getattr__(self, name: str) -> Any:
        # Only called for names that are not dataclass attributes: the protocol fields.
        try:
            return self.__dict__["fields"][name]
        except KeyError:
            raise AttributeError(f"telemetry has no field {name!r}") from None

    @property
    def soc_pct(self) -> float | None:
        """State of charge in percent (charge / capacity), None if the capacity is unknown."""
        cap = self.fields.get("capacity_mah", 0)
        if not cap:
            return None
        return max(0.0, min(100.0, 100.0 * self.fields.get("charge_mah", 0) / cap))

    @property
    def heading_rad(self) -> float:
        return self.fields.get("heading_mrad", 0) / 1000.0

    @property
    def pose(self) -> tuple[float, float, float]:
        """On-robot integrated pose (x mm, y mm, heading rad)."""
        return (float(self.fields.get("x_mm", 0)), float(self.fields.get("y_mm", 0)),
                self.heading_rad)

    @property
    def moving(self) -> bool:
        return self.state in MOVING_STATES

    @property
    def bumper(self) -> bool:
        return bool(self.fields.get("bumps_drops", 0) & 0x03)

    @property
    def wheel_drop(self) -> bool:
        return bool(self.fields.get("bumps_drops", 0) & 0x1C)

    def age(self, now: float) -> float:
        return now - self.received_at

    def as_dict(self) -> dict[str, Any]:
        d = dict(self.fields)
        d.update(received_at=self.received_at, fw_state_name=self.state, soc_pct=self.soc_pct,
                 heading_deg=round(math.degrees(self.heading_rad), 2))
        return d
