"""What a run drives, whichever set-up built it: `sim_setup.open_simulation` (a SimPlant with
the real firmware) or `hardware.open_hardware` (the plant file's links, camera and PLC).

The run loop and the executor see only RunResources; the one thing simulation adds is a
TruthSource (ground truth for the figures), which is None on hardware.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

from ..model.camera import CameraConfig
from ..model.pose import Pose


class TruthSource(Protocol):
    """Ground truth of a simulated plant, read by the metrics (never by control)."""

    def poses(self) -> dict[str, Pose]:
        """Every AGV's true pose now."""

    def wheels(self, agv: str) -> tuple[float, float]:
        """The AGV's true wheel speeds (left, right), mm/s."""

    def commanded(self, agv: str) -> tuple[float, float]:
        """The wheel speeds its Create was last commanded (left, right), mm/s."""


@dataclass
class RunResources:
    session: Any                 # pipeless.session.Session (simulated or wall clock)
    agvs: dict                   # name -> AgvRuntime
    driver: Any                  # StationDriver
    vision_loop: Any = None      # VisionLoop, or None with vision off
    truth: TruthSource | None = None
    camera: CameraConfig | None = None   # the hardware camera's configuration
    kill_link: Callable[[str], None] | None = None  # fault injection (simulator only)
    brokers: list = field(default_factory=list)  # MQTT endpoints of VDA 5050 vehicles

    def close_devices(self) -> None:
        """Camera and PLC connections (closing the session stops the robots)."""
        if self.vision_loop is not None:
            self.vision_loop.source.close()
        for endpoint in self.brokers:
            endpoint.close()
        self.driver.close()

    def close(self) -> None:
        try:
            self.session.close()
        finally:
            self.close_devices()
