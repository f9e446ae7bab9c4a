"""Small immutable value objects shared by every layer: poses, observations, odometry."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any


def wrap_angle(angle: float) -> float:
    """Wrap an angle in radians into (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


@dataclass(frozen=True, slots=True)
class Pose2D:
    """A planar pose in the world frame: metres and radians, yaw in (-pi, pi]."""

    x: float
    y: float
    yaw: float


class PoseSource(StrEnum):
    """Where a published pose came from (the `arena track` `source` field)."""

    CAMERA = "camera"
    ODOMETRY = "odometry"
    FUSED = "fused"


@dataclass(frozen=True, slots=True)
class MarkerObservation:
    """One detected marker in one frame: id and its four image corners (pixels, detector order)."""

    marker_id: int
    corners: tuple[tuple[float, float], ...]


@dataclass(frozen=True, slots=True)
class CameraPose:
    """A robot pose measured by a camera from one frame, stamped with the frame's capture time."""

    robot: str
    marker_id: int
    pose: Pose2D
    t: float
    frame: int
    camera: str
    # The pose's expected standard deviations from this camera's view of the marker (its size
    # in pixels, its distance to the image edge: arena.model.fusion); 0 when not known.
    sigma_xy: float = 0.0
    sigma_yaw: float = 0.0


@dataclass(frozen=True, slots=True)
class OdometrySample:
    """Wheel speeds reported by a robot (rad/s), stamped on the server clock."""

    robot: str
    t: float
    omega_left: float
    omega_right: float


@dataclass(frozen=True, slots=True)
class RobotPose:
    """A tracked robot pose as published to the rest of the system."""

    robot: str
    marker_id: int
    pose: Pose2D
    t: float
    source: PoseSource
    stale: bool = False
    # Capture time of the newest camera frame in this estimate (None: no camera pose yet).
    seen_t: float | None = None


@dataclass(frozen=True, slots=True)
class DriveCommand:
    """Wheel speeds (rad/s) sent to a robot, stamped on the server clock."""

    robot: str
    left: float
    right: float
    ttl_s: float
    t: float


@dataclass(frozen=True, slots=True, eq=False)
class JpegFrame:
    """One camera's JPEG as it came (never re-encoded), for the recording: an overhead camera's
    (`source` its name) or a robot's own (`source` the robot, `pose` its tracked pose at the
    capture as the video relay stamps it, `camera_info` the relay's intrinsics for the stream's
    size on the first frame of a size)."""

    source: str
    t: float  # capture time, the arena's monotonic clock
    data: bytes
    pose: Pose2D | None = None
    camera_info: Mapping[str, Any] | None = None
