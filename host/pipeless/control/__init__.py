"""Control: driving AGVs from pose estimates.

* `MoveFollower` (pose_controller.py): follows a timed trajectory while turning, holds at
  dependency points, and ends on the dock approach pose within 10 mm / 1°.
* `PoseEstimator` (estimator.py): firmware odometry fused with latency-compensated camera
  fixes; `FirmwareClock` maps firmware time to host time.
* `ClassicController` (classic.py): the 2015 rotate–translate–rotate P controller.
* `WheelLimiter` (limits.py), `TimedPath` (trajectory.py), SE(2) helpers (geometry.py).
"""

from .classic import ClassicController
from .estimator import EstimatorConfig, FirmwareClock, PoseEstimator
from .geometry import compose, distance, inverse, pose_error, relative, wrap
from .limits import WheelLimiter
from .pose_controller import FollowerConfig, Lane, MoveFollower, polar_command, tracking_command
from .trajectory import RefSample, TimedPath, TrajectoryError

__all__ = ["ClassicController", "EstimatorConfig", "FirmwareClock", "PoseEstimator", "compose",
           "distance", "inverse", "pose_error", "relative", "wrap", "WheelLimiter",
           "FollowerConfig", "Lane", "MoveFollower", "polar_command", "tracking_command", "RefSample",
           "TimedPath", "TrajectoryError"]
