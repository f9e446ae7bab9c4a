"""Photo-realistic-enough rendering of planar markers and robot boxes through a distorted camera.

The image is rendered as an ideal pinhole view at 2x supersampling (every planar patch warped with
its exact homography), box-filtered down, then distorted by a remap built from the exact inverse
lens model, so the geometry of every marker corner is known to a small fraction of a pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from arena.model.geometry import RigidTransform, undistort_to_normalized

SUPERSAMPLE = 2


@dataclass(frozen=True)
class Patch:
    """A flat square texture lying in a horizontal plane: centre, yaw, height and side (metres)."""

    image: np.ndarray  # uint8 gray, square
    x: float
    y: float
    yaw: float
    z: float
    side: float


class PinholeCanvas:
    """The 2x supersampled ideal (undistorted) image plane covering the whole distorted view."""

    def __init__(
        self,
        matrix: np.ndarray,
        dist: np.ndarray,
        width: int,
        height: int,
        world_to_camera: RigidTransform,
    ) -> None:
        """Size the canvas so that every distorted pixel's ideal position falls inside it."""
        self.world_to_camera = world_to_camera
        self.width, self.height = width, height
        grid_x, grid_y = np.meshgrid(
            np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64)
        )
        pixels = np.column_stack([grid_x.ravel(), grid_y.ravel()])
        norm = undistort_to_normalized(pixels, matrix, dist)
        ideal = norm * [matrix[0, 0], matrix[1, 1]] + [matrix[0, 2], matrix[1, 2]]
        pad = 4.0
        self.origin = np.floor(ideal.min(axis=0) - pad)
        far = np.ceil(ideal.max(axis=0) + pad)
        self.size1 = (int(far[0] - self.origin[0]), int(far[1] - self.origin[1]))
        # Ideal canvas (1x) pixel of every distorted pixel: the remap tables.
        local = (ideal - self.origin).astype(np.float32)
        self.map_x = local[:, 0].reshape(height, width).copy()
        self.map_y = local[:, 1].reshape(height, width).copy()
        k1 = matrix.copy()
        k1[0, 2] -= self.origin[0]
        k1[1, 2] -= self.origin[1]
        s = SUPERSAMPLE
        # 1x pixel centre i is the mean of 2x centres s*i .. s*i+s-1.
        self.matrix2 = np.array(
            [
                [s * k1[0, 0], 0, s * k1[0, 2] + (s - 1) / 2],
                [0, s * k1[1, 1], s * k1[1, 2] + (s - 1) / 2],
                [0, 0, 1],
            ]
        )
        self.size2 = (self.size1[0] * s, self.size1[1] * s)

    def project(self, points: np.ndarray) -> np.ndarray:
        """Project (N, 3) world points to 2x canvas pixels."""
        cam = self.world_to_camera.apply(points)
        uvw = cam @ self.matrix2.T
        return uvw[:, :2] / uvw[:, 2:3]

    def plane_homography(self, x: float, y: float, yaw: float, z: float) -> np.ndarray:
        """Homography from local plane coordinates (metres, +y up) to 2x canvas pixels."""
        c, s = np.cos(yaw), np.sin(yaw)
        rot = self.world_to_camera.rotation
        a = rot @ np.array([c, s, 0.0])
        b = rot @ np.array([-s, c, 0.0])
        o = self.world_to_camera.apply(np.array([[x, y, z]]))[0]
        return self.matrix2 @ np.column_stack([a, b, o])

    def patch_homography(self, patch: Patch) -> np.ndarray:
        """Homography from the patch's texture pixel centres to 2x canvas pixels."""
        n = patch.image.shape[0]
        k = patch.side / n
        # Texture pixel u covers local x in [u k - side/2, (u+1) k - side/2]; v grows downwards.
        tex_to_local = np.array(
            [[k, 0, k / 2 - patch.side / 2], [0, -k, patch.side / 2 - k / 2], [0, 0, 1]]
        )
        return self.plane_homography(patch.x, patch.y, patch.yaw, patch.z) @ tex_to_local

    def finish(self, canvas2: np.ndarray) -> np.ndarray:
        """Box-filter the 2x canvas to 1x and apply the lens distortion (float32 result)."""
        small = cv2.resize(canvas2, self.size1, interpolation=cv2.INTER_AREA)
        return cv2.remap(
            small, self.map_x, self.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )


def bounding_box(
    points: np.ndarray, shape: tuple[int, int], pad: int = 3
) -> tuple[int, ...] | None:
    """Integer (x0, y0, x1, y1) around 2D points, clipped to an image of `shape`; None if empty."""
    x0, y0 = np.floor(points.min(axis=0)).astype(int) - pad
    x1, y1 = np.ceil(points.max(axis=0)).astype(int) + pad
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, shape[1]), min(y1, shape[0])
    if x1 <= x0 or y1 <= y0:
        return None
    return int(x0), int(y0), int(x1), int(y1)


def draw_patch(
    canvas2: np.ndarray, geometry: PinholeCanvas, patch: Patch, origin: tuple[int, int] = (0, 0)
) -> None:
    """Warp a patch onto `canvas2` (a 2x canvas or a tile of it starting at `origin`)."""
    hom = geometry.patch_homography(patch)
    n = patch.image.shape[0]
    corners = np.array([[-0.5, -0.5], [n - 0.5, -0.5], [n - 0.5, n - 0.5], [-0.5, n - 0.5]])
    proj = cv2.perspectiveTransform(corners.reshape(-1, 1, 2), hom).reshape(-1, 2)
    proj -= origin
    box = bounding_box(proj, canvas2.shape[:2])
    if box is None:
        return
    x0, y0, x1, y1 = box
    shift = np.array([[1, 0, -x0 - origin[0]], [0, 1, -y0 - origin[1]], [0, 0, 1]], float)
    roi = canvas2[y0:y1, x0:x1]
    # BORDER_TRANSPARENT leaves pixels outside the patch untouched: compositing for free.
    cv2.warpPerspective(
        patch.image,
        shift @ hom,
        (x1 - x0, y1 - y0),
        dst=roi,
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_TRANSPARENT,
    )


def draw_polygon(
    canvas2: np.ndarray, points: np.ndarray, value: int, origin: tuple[int, int] = (0, 0)
) -> None:
    """Fill a convex polygon given in 2x canvas pixels (subpixel, antialiased)."""
    pts = np.round((points - origin) * 16).astype(np.int32)
    hull = cv2.convexHull(pts)
    cv2.fillConvexPoly(canvas2, hull, int(value), lineType=cv2.LINE_AA, shift=4)


def floor_texture(rng: np.random.Generator, size: int = 1024) -> np.ndarray:
    """A mottled floor (low-frequency blotches plus fine grain), uint8 gray."""
    coarse = cv2.resize(
        rng.normal(0, 1, (16, 16)).astype(np.float32), (size, size), interpolation=cv2.INTER_CUBIC
    )
    mid = cv2.resize(
        rng.normal(0, 1, (96, 96)).astype(np.float32), (size, size), interpolation=cv2.INTER_CUBIC
    )
    fine = cv2.GaussianBlur(rng.normal(0, 1, (size, size)).astype(np.float32), (0, 0), 1.2)
    tex = 150 + 18 * coarse + 10 * mid + 10 * fine
    return np.clip(tex, 60, 230).astype(np.uint8)


def light_field(width: int, height: int, rng: np.random.Generator) -> np.ndarray:
    """Uneven light: a vignette, a linear gradient and a soft hot spot (gain ~0.55..1.1)."""
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    nx, ny = (xx - width / 2) / (width / 2), (yy - height / 2) / (height / 2)
    vignette = 1.0 - 0.22 * (nx**2 + ny**2) / 2
    angle = rng.uniform(0, 2 * np.pi)
    gradient = 1.0 + 0.15 * (np.cos(angle) * nx + np.sin(angle) * ny)
    sx, sy = rng.uniform(-0.6, 0.6, 2)
    spot = 0.12 * np.exp(-((nx - sx) ** 2 + (ny - sy) ** 2) / 0.3)
    return (vignette * gradient + spot).astype(np.float32)
