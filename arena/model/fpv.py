"""A robot's own (first-person) camera: mount, extrinsics and projection with lens distortion.

The one camera frame convention of the server relay, the simulator and the player page:

- The camera centre is the robot pose (x, y, yaw) composed with the mount offset: with
  f = (cos yaw, sin yaw, 0) the robot's forward and r = (sin yaw, -cos yaw, 0) its right,
  C = (x, y, 0) + forward * f + right * r + height * z, where height = marker_height_m + up
  (`camera_offset_m.up` is counted from the robot's marker, the tracked top).
- The camera looks along the robot's forward, image x to the robot's right, image y down
  (OpenCV's camera frame: z_c = forward, x_c = right, y_c = down). `pitch` (radians, 0 unless
  configured) turns the view about x_c; positive raises it (nose up).
- Pixels are OpenCV's: (0, 0) is the centre of the top-left pixel; intrinsics are a camera matrix
  and the distortion k1, k2, p1, p2, k3 (Brown–Conrady, as cv2.projectPoints).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arena.model.geometry import RigidTransform
from arena.model.intrinsics import matrix_problem
from arena.model.types import Pose2D


@dataclass(frozen=True, slots=True)
class CameraMount:
    """Where a robot's camera sits: metres ahead of and right of the marker centre, above the floor."""

    forward: float = 0.0
    right: float = 0.0
    height: float = 0.0
    pitch: float = 0.0

    def __post_init__(self) -> None:
        """A mount must be finite and look ahead, not up or down."""
        if not all(math.isfinite(v) for v in (self.forward, self.right, self.height, self.pitch)):
            raise ValueError(f"camera mount values must be finite: {self}")
        if abs(self.pitch) >= math.pi / 2:
            raise ValueError(f"camera pitch must be within ±90°: {self}")

    @classmethod
    def on_robot(
        cls, forward: float, right: float, up: float, marker_height_m: float, pitch: float = 0.0
    ) -> CameraMount:
        """The mount of `camera_offset_m` {forward, right, up}: `up` is counted from the marker."""
        return cls(forward, right, marker_height_m + up, pitch)


@dataclass(frozen=True, slots=True)
class Intrinsics:
    """Pinhole intrinsics of one image size with OpenCV's five distortion coefficients."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0

    def __post_init__(self) -> None:
        """Reject impossible values (a bad calibration must not reach a renderer or a page)."""
        if not all(math.isfinite(v) for v in (self.k1, self.k2, self.p1, self.p2, self.k3)):
            raise ValueError(f"distortion coefficients must be finite: {self}")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"the image size must be positive: {self}")
        problem = matrix_problem(self.matrix)
        if problem is not None:
            raise ValueError(f"intrinsics with a camera matrix {problem}: {self}")

    @classmethod
    def from_matrix(
        cls, matrix: np.ndarray, dist: np.ndarray, width: int, height: int
    ) -> Intrinsics:
        """From an OpenCV camera matrix and distortion vector (only the 5-term model)."""
        m = np.asarray(matrix, dtype=np.float64).reshape(3, 3)
        d = np.zeros(5)
        given = np.asarray(dist, dtype=np.float64).reshape(-1)
        if np.any(given[5:] != 0):
            raise ValueError("only the 5-coefficient distortion model (k1, k2, p1, p2, k3) is used")
        d[: min(5, given.size)] = given[:5]
        k1, k2, p1, p2, k3 = (float(v) for v in d)
        return cls(float(m[0, 0]), float(m[1, 1]), float(m[0, 2]), float(m[1, 2]),
                   int(width), int(height), k1, k2, p1, p2, k3)  # fmt: skip

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def dist(self) -> np.ndarray:
        """(k1, k2, p1, p2, k3) as OpenCV orders them."""
        return np.array([self.k1, self.k2, self.p1, self.p2, self.k3])

    def message(self) -> dict[str, object]:
        """Plain types for the wire: fx, fy, cx, cy, width, height, dist {k1, k2, p1, p2, k3}."""
        dist = {"k1": self.k1, "k2": self.k2, "p1": self.p1, "p2": self.p2, "k3": self.k3}
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
                "width": self.width, "height": self.height, "dist": dist}  # fmt: skip


def camera_axes(yaw: float, pitch: float = 0.0) -> np.ndarray:
    """Rows x_c (image right), y_c (image down), z_c (optical axis) in world coordinates."""
    c, s = math.cos(yaw), math.sin(yaw)
    forward = np.array([c, s, 0.0])
    right = np.array([s, -c, 0.0])
    up = np.array([0.0, 0.0, 1.0])
    cp, sp = math.cos(pitch), math.sin(pitch)
    axis = cp * forward + sp * up
    down = sp * forward - cp * up
    return np.array([right, down, axis])


def camera_centre(pose: Pose2D, mount: CameraMount) -> np.ndarray:
    """The camera centre in world coordinates (metres)."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return np.array(
        [
            pose.x + mount.forward * c + mount.right * s,
            pose.y + mount.forward * s - mount.right * c,
            mount.height,
        ]
    )


def world_to_camera(pose: Pose2D, mount: CameraMount) -> RigidTransform:
    """The rigid transform taking world points into the robot camera's frame."""
    rotation = camera_axes(pose.yaw, mount.pitch)
    return RigidTransform(rotation, -rotation @ camera_centre(pose, mount))


def distort(normalized: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """Brown–Conrady distortion of (N, 2) normalized ideal points (x/z, y/z)."""
    xy = np.asarray(normalized, dtype=np.float64).reshape(-1, 2)
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (intr.k1 + r2 * (intr.k2 + r2 * intr.k3))
    xd = x * radial + 2.0 * intr.p1 * x * y + intr.p2 * (r2 + 2.0 * x * x)
    yd = y * radial + intr.p1 * (r2 + 2.0 * y * y) + 2.0 * intr.p2 * x * y
    return np.column_stack([xd, yd])


def project_camera_points(
    points: np.ndarray, intr: Intrinsics, near: float = 1e-3, distorted: bool = True
) -> np.ndarray:
    """(N, 3) points in the camera frame -> (N, 2) pixels; NaN rows for points not in front."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    z = pts[:, 2]
    ahead = z > near
    with np.errstate(divide="ignore", invalid="ignore"):
        norm = pts[:, :2] / np.where(ahead, z, 1.0)[:, None]
    if distorted:
        norm = distort(norm, intr)
    pixels = norm * [intr.fx, intr.fy] + [intr.cx, intr.cy]
    pixels[~ahead] = np.nan
    return pixels


def project_world_points(
    points: np.ndarray, pose: Pose2D, mount: CameraMount, intr: Intrinsics, distorted: bool = True
) -> np.ndarray:
    """(N, 3) world points -> (N, 2) pixels of the robot's camera (NaN behind it)."""
    return project_camera_points(
        world_to_camera(pose, mount).apply(points), intr, distorted=distorted
    )


def floor_homography(pose: Pose2D, mount: CameraMount, matrix: np.ndarray) -> np.ndarray:
    """The homography from floor points (x, y, 1) at z = 0 to ideal (undistorted) pixels."""
    transform = world_to_camera(pose, mount)
    rot = transform.rotation
    homography: np.ndarray = np.asarray(matrix, dtype=np.float64) @ np.column_stack(
        [rot[:, 0], rot[:, 1], transform.translation]
    )
    return homography


def clip_near(polygon: np.ndarray, near: float) -> np.ndarray:
    """Clip a convex (N, 3) camera-frame polygon to z >= near (Sutherland–Hodgman, one plane)."""
    pts = np.asarray(polygon, dtype=np.float64).reshape(-1, 3)
    out: list[np.ndarray] = []
    for i, current in enumerate(pts):
        previous = pts[i - 1]
        inside_now, inside_before = current[2] >= near, previous[2] >= near
        if inside_now != inside_before:
            share = (near - previous[2]) / (current[2] - previous[2])
            out.append(previous + share * (current - previous))
        if inside_now:
            out.append(current)
    return np.array(out).reshape(-1, 3)
