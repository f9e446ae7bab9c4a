"""Robot poses from marker corners: undistorted corner rays intersected with z = marker height."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import cv2
import numpy as np

from arena.config import RobotConfig
from arena.model.geometry import (
    RigidTransform,
    intersect_rays_with_plane,
    marker_object_points,
    undistort_to_normalized,
    yaw_of_rotation,
)
from arena.model.types import Pose2D, wrap_angle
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
    """Poses of the robots among `detections` (which must already be filtered and unique).

    Every marker of the frame is undistorted, cut with its plane and checked in one set of
    array operations (a frame's ten robots in a fifth of the time one by one took).
    """
    mine = [d for d in detections if d.marker_id in robots]
    if not mine:
        return []
    configs = [robots[d.marker_id] for d in mine]
    corners = np.vstack([d.corners for d in mine])
    normalized = undistort_to_normalized(corners, model.matrix, model.dist)
    heights = np.repeat([r.marker_height_m for r in configs], 4)
    world = intersect_rays_with_plane(normalized, world_to_camera, heights).reshape(-1, 4, 3)
    sizes = np.array([r.marker_size_m for r in configs])
    square = _is_expected_square(world, sizes)
    centres, forwards = _centres_and_forwards(world)
    located = []
    for i, (det, robot) in enumerate(zip(mine, configs, strict=True)):
        if square[i]:
            yaw = wrap_angle(math.atan2(forwards[i, 1], forwards[i, 0]))
            pose = Pose2D(float(centres[i, 0]), float(centres[i, 1]), yaw)
            located.append(LocatedMarker(robot, det, pose, LocateMethod.RAY_PLANE))
            continue
        pnp = pnp_pose(det.corners, robot.marker_size_m, world_to_camera, model)
        if pnp is not None:
            located.append(LocatedMarker(robot, det, pnp, LocateMethod.PNP))
    return located


def _is_expected_square(world: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Which (M, 4, 3) back-projected quads are finite squares of their printed `sizes`."""
    flat = world[:, :, :2]
    sides = np.linalg.norm(flat - flat[:, [1, 2, 3, 0]], axis=2)  # (M, 4)
    with np.errstate(invalid="ignore"):
        fits = np.all(np.abs(sides / sizes[:, None] - 1.0) <= _SIDE_TOLERANCE, axis=1)
    result: np.ndarray = fits & np.all(np.isfinite(world), axis=(1, 2))
    return result


def _centres_and_forwards(world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each quad's centre and forward (marker +y) direction, as pose_from_corners takes them:
    both edge directions (the +y edges and the +x edges turned by 90°), so that perspective
    errors on opposite sides cancel."""
    c = world[:, :, :2]
    centres = c.mean(axis=1)
    up = (c[:, 0] + c[:, 1]) - (c[:, 3] + c[:, 2])
    right = (c[:, 1] + c[:, 2]) - (c[:, 0] + c[:, 3])
    forwards = up + np.column_stack([-right[:, 1], right[:, 0]])
    return centres, forwards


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
