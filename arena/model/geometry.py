"""Pure camera geometry: undistortion, rigid transforms, ray–plane intersection, marker poses."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from arena.model.types import Pose2D, wrap_angle

# Undistortion is iterative; the default 5 iterations leave ~0.05 px of error at the image
# corners of a barrel lens, which is a millimetre on the floor. These criteria make it exact.
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-12)


@dataclass(frozen=True)
class RigidTransform:
    """A rotation R and translation t mapping points p -> R @ p + t (e.g. world -> camera)."""

    rotation: np.ndarray
    translation: np.ndarray

    @classmethod
    def identity(cls) -> RigidTransform:
        """The transform that changes nothing."""
        return cls(np.eye(3), np.zeros(3))

    @classmethod
    def from_rvec_tvec(cls, rvec: np.ndarray, tvec: np.ndarray) -> RigidTransform:
        """Build from OpenCV's Rodrigues vector and translation (as solvePnP returns them)."""
        rotation, _ = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3))
        return cls(rotation, np.asarray(tvec, dtype=np.float64).reshape(3))

    def rvec_tvec(self) -> tuple[np.ndarray, np.ndarray]:
        """OpenCV's (rvec, tvec) pair for this transform."""
        rvec, _ = cv2.Rodrigues(self.rotation)
        return rvec.reshape(3), self.translation.copy()

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Transform an (N, 3) array of points."""
        moved: np.ndarray = (
            np.asarray(points, dtype=np.float64) @ self.rotation.T + self.translation
        )
        return moved

    def inverse(self) -> RigidTransform:
        """The transform going the other way."""
        rot_t = self.rotation.T
        return RigidTransform(rot_t, -rot_t @ self.translation)

    def compose(self, inner: RigidTransform) -> RigidTransform:
        """`self ∘ inner`: first apply `inner`, then `self`."""
        return RigidTransform(
            self.rotation @ inner.rotation, self.rotation @ inner.translation + self.translation
        )


def average_rotations(rotations: list[np.ndarray]) -> np.ndarray:
    """The chordal L2 mean of rotation matrices (SVD projection of their sum onto SO(3))."""
    total = np.sum(np.asarray(rotations, dtype=np.float64), axis=0)
    u, _, vt = np.linalg.svd(total)
    fix = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    mean: np.ndarray = u @ fix @ vt
    return mean


def rotation_angle_between(a: np.ndarray, b: np.ndarray) -> float:
    """The angle in radians of the rotation taking `a` to `b`."""
    cos = (np.trace(a.T @ b) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, float(cos))))


def undistort_to_normalized(pixels: np.ndarray, matrix: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Map (N, 2) distorted pixels to (N, 2) normalized image coordinates (x/z, y/z)."""
    pts = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
    out = cv2.undistortPoints(pts, matrix, dist, R=None, P=None, criteria=_UNDISTORT_CRITERIA)
    return out.reshape(-1, 2)


def intersect_rays_with_plane(
    normalized: np.ndarray, world_to_camera: RigidTransform, plane_z: float | np.ndarray
) -> np.ndarray:
    """Intersect the camera rays through normalized points with the world plane z = plane_z
    (one height, or (N,) heights: each point's own plane).

    Returns (N, 3) world points; rows are NaN where a ray is parallel to the plane or the
    intersection lies behind the camera.
    """
    norm = np.asarray(normalized, dtype=np.float64).reshape(-1, 2)
    rays_cam = np.column_stack([norm, np.ones(len(norm))])
    rot_t = world_to_camera.rotation.T
    centre = -rot_t @ world_to_camera.translation
    rays = rays_cam @ rot_t.T  # directions in the world frame
    dz = rays[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = (plane_z - centre[2]) / dz
    # Grazing rays (|dz| ~ 0) meet the plane at absurd distances: treat them as parallel.
    bad = ~np.isfinite(scale) | (scale <= 0.0) | (np.abs(dz) < 1e-9)
    points: np.ndarray = centre + rays * scale[:, None]
    points[bad] = np.nan
    return points


def marker_object_points(size: float) -> np.ndarray:
    """A square marker's corners in its own frame (TL, TR, BR, BL; +x right, +y up, z = 0)."""
    half = size / 2.0
    return np.array(
        [[-half, half, 0.0], [half, half, 0.0], [half, -half, 0.0], [-half, -half, 0.0]]
    )


def pose_from_corners(corners: np.ndarray) -> Pose2D:
    """A planar pose from a marker's 4 world corners (TL, TR, BR, BL), forward = marker +y.

    Position is the mean of the corners; yaw uses both edge directions (the +y edges and the
    +x edges turned by 90°) so that perspective errors on opposite sides cancel.
    """
    c = np.asarray(corners, dtype=np.float64)[:, :2]
    centre = c.mean(axis=0)
    up = (c[0] + c[1]) - (c[3] + c[2])  # bottom -> top: marker +y
    right = (c[1] + c[2]) - (c[0] + c[3])  # left -> right: marker +x
    forward = up + np.array([-right[1], right[0]])  # +x turned CCW by 90° is +y
    yaw = wrap_angle(math.atan2(forward[1], forward[0]))
    return Pose2D(float(centre[0]), float(centre[1]), yaw)


def square_side_lengths(corners: np.ndarray) -> np.ndarray:
    """The four side lengths of a quad given as (4, 2|3) corners in order."""
    c = np.asarray(corners, dtype=np.float64)
    lengths: np.ndarray = np.linalg.norm(c - np.roll(c, -1, axis=0), axis=1)
    return lengths


def yaw_of_rotation(rotation: np.ndarray) -> float:
    """Yaw of a marker frame's +y axis projected on the world xy plane (for PnP results)."""
    forward = rotation[:, 1]
    return wrap_angle(math.atan2(forward[1], forward[0]))
