"""The world frame `camera`: the floor plane from the robots' own markers, seen by one camera.

No marker lies on the floor (seed 001 tracked relative to its top camera), so the frame is the
camera's: the origin is the floor point on the optical axis (the ray through the principal
point), +x the image's left-to-right direction laid on the floor, +y 90° counter-clockwise from
+x seen from above (the image's bottom-to-top), z up.

The floor comes from the robots' markers, each flat on its robot at its configured height: the
plane (normal and distance from the camera) is the one for which every marker's corner rays,
cut at that marker's height, make a square of the marker's printed size. One least-squares fit
over every marker of every gathered frame (markers spread over the floor pin the tilt; the size
pins the distance), started from the markers' own PnP normals.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from arena.model.geometry import (
    RigidTransform,
    intersect_rays_with_plane,
    marker_object_points,
    pose_from_corners,
    undistort_to_normalized,
)
from arena.vision.camera_model import CameraModel

# The optical axis must meet the floor at a steeper angle than this (cosine against the normal).
_MIN_AXIS_COS = 0.1
# Residuals (metres) beyond this count less (a corner of a marker a hand half covers).
_ROBUST_SCALE_M = 0.003
# Points along each image edge whose rays outline the footprint.
_EDGE_POINTS = 16


class FloorError(ValueError):
    """The markers gathered do not give a floor the camera looks at."""


@dataclass(frozen=True)
class MarkerSample:
    """One robot marker in one frame: its pixel corners (TL, TR, BR, BL) and what is known."""

    corners: np.ndarray  # (4, 2) pixels
    size_m: float
    height_m: float


@dataclass(frozen=True)
class Floor:
    """The floor plane in camera coordinates: unit normal `normal` (pointing at the camera) and
    the camera's height `distance_m` above it: points X on it satisfy normal @ X + distance = 0."""

    normal: np.ndarray
    distance_m: float

    @classmethod
    def of_world(cls, world_to_camera: RigidTransform) -> Floor:
        """The plane z = 0 of a world frame the camera is placed in (a simulated scene's)."""
        centre = world_to_camera.inverse().translation
        return cls(world_to_camera.rotation[:, 2].copy(), float(centre[2]))

    def world_to_camera(self) -> RigidTransform:
        """The `camera` world frame as a world -> camera transform."""
        n = self.normal
        if -n[2] < _MIN_AXIS_COS:
            raise FloorError("the camera's optical axis does not meet the floor in front of it")
        origin = np.array([0.0, 0.0, -self.distance_m / n[2]])
        # The floor line the image's middle row shows (in the plane camera y = 0), left to right.
        x_axis = np.array([-n[2], 0.0, n[0]])
        x_axis /= np.linalg.norm(x_axis)
        y_axis = np.cross(n, x_axis)
        return RigidTransform(np.column_stack([x_axis, y_axis, n]), origin)


def _normal(params: np.ndarray, base: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The unit normal the two tilt parameters give."""
    n = base + params[0] * u + params[1] * v
    normal: np.ndarray = n / np.linalg.norm(n)
    return normal


def _square_residuals(points: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """(M, 6): the four sides and two diagonals of each back-projected quad minus the square's."""
    sides = np.linalg.norm(points - np.roll(points, 1, axis=1), axis=2) - sizes[:, None]
    diagonals = np.linalg.norm(points[:, :2] - points[:, 2:], axis=2) - np.sqrt(2) * sizes[:, None]
    return np.concatenate([sides, diagonals], axis=1)


def _initial(samples: list[MarkerSample], model: CameraModel) -> tuple[np.ndarray, float]:
    """The mean of the markers' own PnP normals, and the mean distance they give."""
    normals, distances = [], []
    for sample in samples:
        ok, rvec, tvec = cv2.solvePnP(
            marker_object_points(sample.size_m),
            sample.corners.astype(np.float64),
            model.matrix,
            model.dist,
            flags=cv2.SOLVEPNP_IPPE_SQUARE,
        )
        if not ok:
            continue
        pose = RigidTransform.from_rvec_tvec(rvec, tvec)
        normal = pose.rotation[:, 2]
        if normal @ pose.translation > 0:  # the face looks at the camera
            normal = -normal
        normals.append(normal)
        distances.append(sample.height_m - normal @ pose.translation)
    if not normals:
        raise FloorError("no robot marker gave a pose")
    mean = np.mean(normals, axis=0)
    mean /= np.linalg.norm(mean)
    return mean, float(np.mean(distances))


def fit_floor(samples: list[MarkerSample], model: CameraModel) -> tuple[Floor, float]:
    """The floor every sample agrees on, and the RMS of the square residuals (metres)."""
    from scipy.optimize import least_squares  # imported when first needed: slow

    if not samples:
        raise FloorError("no robot marker seen")
    base, distance = _initial(samples, model)
    pixels = np.stack([s.corners for s in samples]).reshape(-1, 2)
    rays = np.column_stack(
        [undistort_to_normalized(pixels, model.matrix, model.dist), np.ones(len(pixels))]
    ).reshape(-1, 4, 3)
    sizes = np.array([s.size_m for s in samples])
    heights = np.array([s.height_m for s in samples])
    u = np.cross(base, [1.0, 0.0, 0.0] if abs(base[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(base, u)

    def residuals(params: np.ndarray) -> np.ndarray:
        """Every quad's departure from its square, cut at its marker's height."""
        normal = _normal(params, base, u, v)
        along = rays @ normal  # (M, 4)
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = (heights[:, None] - params[2]) / along
        scale = np.where(np.isfinite(scale) & (scale > 0), scale, 1e3)
        return _square_residuals(rays * scale[..., None], sizes).ravel()

    fit = least_squares(
        residuals,
        np.array([0.0, 0.0, distance]),
        loss="soft_l1",
        f_scale=_ROBUST_SCALE_M,
        x_scale=np.array([0.01, 0.01, 0.01 * max(distance, 0.1)]),
    )
    if not fit.success or fit.x[2] <= float(heights.max()):
        raise FloorError("the robot markers do not agree on a floor below the camera")
    rms = float(np.sqrt(np.mean(residuals(fit.x) ** 2)))
    return Floor(_normal(fit.x, base, u, v), float(fit.x[2])), rms


def reprojection_px(
    samples: list[MarkerSample], world_to_camera: RigidTransform, model: CameraModel
) -> float:
    """RMS pixel distance between the detected corners and each marker's fitted square."""
    errors = []
    for sample in samples:
        normalized = undistort_to_normalized(sample.corners, model.matrix, model.dist)
        world = intersect_rays_with_plane(normalized, world_to_camera, sample.height_m)
        if not np.all(np.isfinite(world)):
            continue
        pose = pose_from_corners(world)
        c, s = np.cos(pose.yaw), np.sin(pose.yaw)
        # The marker's +y is the robot's forward (yaw counts from world +x).
        turn = np.array([[s, c, 0.0], [-c, s, 0.0], [0.0, 0.0, 1.0]])
        ideal = marker_object_points(sample.size_m) @ turn.T + [pose.x, pose.y, sample.height_m]
        camera = world_to_camera.apply(ideal)
        projected, _ = cv2.projectPoints(camera, np.zeros(3), np.zeros(3), model.matrix, model.dist)
        errors.append(np.sum((projected.reshape(-1, 2) - sample.corners) ** 2, axis=1))
    return float(np.sqrt(np.mean(np.concatenate(errors)))) if errors else float("nan")


def _edges_on_floor(
    world_to_camera: RigidTransform, model: CameraModel
) -> dict[str, np.ndarray] | None:
    """The image's four edges (top and bottom left to right, left and right top to bottom)
    laid on the floor z = 0, or None when some edge looks above the horizon."""
    width, height = model.size
    steps = np.linspace(0.0, 1.0, _EDGE_POINTS)
    edges = {
        "left": np.column_stack([np.zeros_like(steps), steps * (height - 1)]),
        "right": np.column_stack([np.full_like(steps, width - 1), steps * (height - 1)]),
        "top": np.column_stack([steps * (width - 1), np.zeros_like(steps)]),
        "bottom": np.column_stack([steps * (width - 1), np.full_like(steps, height - 1)]),
    }
    floor = {}
    for name, pixels in edges.items():
        normalized = undistort_to_normalized(pixels, model.matrix, model.dist)
        points = intersect_rays_with_plane(normalized, world_to_camera, 0.0)
        if not np.all(np.isfinite(points)):
            return None
        floor[name] = points
    return floor


def footprint(
    world_to_camera: RigidTransform, model: CameraModel
) -> tuple[float, float, float, float] | None:
    """The largest axis-aligned floor rectangle (x_min, y_min, x_max, y_max) the whole of which
    the camera sees (inside the outline of its image edges on the floor); None when the top of
    the image looks above the horizon."""
    floor = _edges_on_floor(world_to_camera, model)
    if floor is None:
        return None
    x_min, x_max = floor["left"][:, 0].max(), floor["right"][:, 0].min()
    y_min, y_max = floor["bottom"][:, 1].max(), floor["top"][:, 1].min()
    if x_max <= x_min or y_max <= y_min:
        return None
    return (float(x_min), float(y_min), float(x_max), float(y_max))


def floor_outline(
    world_to_camera: RigidTransform, model: CameraModel
) -> tuple[tuple[float, float], ...] | None:
    """The floor the camera sees: its image's border laid on z = 0 (distortion included), as a
    polygon of world (x, y) points around the image; None when the image reaches the horizon."""
    floor = _edges_on_floor(world_to_camera, model)
    if floor is None:
        return None
    ring = np.vstack(
        [
            floor["top"][:-1],
            floor["right"][:-1],
            floor["bottom"][::-1][:-1],
            floor["left"][::-1][:-1],
        ]
    )
    return tuple((float(x), float(y)) for x, y, _ in ring)
