"""Robot poses from marker corners: undistorted corner rays intersected with z = marker height."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import cv2
import numpy as np

from arena.config import RobotConfig
from arena.model.geometry import (
    RigidTransform,
    intersect_rays_with_plane,
    marker_object_points,
    pose_from_corners,
    square_side_lengths,
    undistort_to_normalized,
    yaw_of_rotation,
)
from arena.model.types import Pose2D
from arena.vision.camera_model import CameraModel
from arena.vision.detect import Detection

# A back-projected quad whose sides differ from the printed size by more than this is not lying
# in the expected plane (robot lifted, tilted, wrong height configured): PnP is used instead.
_SIDE_TOLERANCE = 0.15


class LocateMethod(StrEnum):
    """How a pose was obtained."""

    RAY_PLANE = "ray_plane"
    PNP = "pnp"


@dataclass(frozen=True)
class LocatedMarker:
    """A robot's pose from one detection."""

    robot: RobotConfig
    detection: Detection
    pose: Pose2D
    method: LocateMethod


def locate_robots(
    detections: list[Detection],
    robots: dict[int, RobotConfig],
    world_to_camera: RigidTransform,
    model: CameraModel,
) -> list[LocatedMarker]:
    """Poses of the robots among `detections` (which must already be filtered and unique)."""
    mine = [d for d in detections if d.marker_id in robots]
    if not mine:
        return []
    corners = np.vstack([d.corners for d in mine])
    normalized = undistort_to_normalized(corners, model.matrix, model.dist).reshape(-1, 4, 2)
    located = []
    for det, norm in zip(mine, normalized, strict=True):
        robot = robots[det.marker_id]
        world = intersect_rays_with_plane(norm, world_to_camera, robot.marker_height_m)
        pose = _ray_plane_pose(world, robot.marker_size_m)
        if pose is not None:
            located.append(LocatedMarker(robot, det, pose, LocateMethod.RAY_PLANE))
            continue
        pose = pnp_pose(det.corners, robot.marker_size_m, world_to_camera, model)
        if pose is not None:
            located.append(LocatedMarker(robot, det, pose, LocateMethod.PNP))
    return located


def _ray_plane_pose(world: np.ndarray, size: float) -> Pose2D | None:
    """Pose from back-projected corners, or None when the quad is not the expected square."""
    if not np.all(np.isfinite(world)):
        return None
    sides = square_side_lengths(world[:, :2])
    if np.any(np.abs(sides / size - 1.0) > _SIDE_TOLERANCE):
        return None
    return pose_from_corners(world)


def pnp_pose(
    corners: np.ndarray, size: float, world_to_camera: RigidTransform, model: CameraModel
) -> Pose2D | None:
    """Fallback: one IPPE_SQUARE PnP for the marker, expressed in the world frame."""
    ok, rvec, tvec = cv2.solvePnP(
        marker_object_points(size),
        corners.astype(np.float64),
        model.matrix,
        model.dist,
        flags=cv2.SOLVEPNP_IPPE_SQUARE,
    )
    if not ok:
        return None
    marker_to_camera = RigidTransform.from_rvec_tvec(rvec, tvec)
    marker_to_world = world_to_camera.inverse().compose(marker_to_camera)
    x, y, _ = marker_to_world.translation
    return Pose2D(float(x), float(y), yaw_of_rotation(marker_to_world.rotation))
