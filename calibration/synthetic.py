"""Synthetic calibration views: a flat textured board seen through a known camera (tests, bench)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .boards import ChessboardSpec


@dataclass(frozen=True, eq=False)
class PinholeCamera:
    """A known camera: intrinsics, distortion and image size."""

    camera_matrix: np.ndarray
    dist: np.ndarray
    size: tuple[int, int]


@dataclass(frozen=True, eq=False)
class Texture:
    """A planar texture: the image and how many metres one pixel spans on the plane."""

    image: np.ndarray
    metres_per_px: float


def chessboard_texture(spec: ChessboardSpec, px_per_square: int = 40) -> Texture:
    """The printed chessboard with one square of white margin all round."""
    squares_x, squares_y = spec.squares
    cells = np.indices((squares_y, squares_x)).sum(axis=0) % 2 == 0
    board = np.where(cells, 0, 255).astype(np.uint8)
    board = np.kron(board, np.ones((px_per_square, px_per_square), np.uint8))
    bordered = cv2.copyMakeBorder(board, *(px_per_square,) * 4, cv2.BORDER_CONSTANT, value=255)
    return Texture(bordered, spec.square_m / px_per_square)


def undistorted_rays(camera: PinholeCamera) -> np.ndarray:
    """Normalized ray (x, y) of every output pixel, (H, W, 2) float32; reusable for each view."""
    width, height = camera.size
    us, vs = np.meshgrid(np.arange(width, dtype=np.float32), np.arange(height, dtype=np.float32))
    pixels = np.stack([us, vs], axis=-1).reshape(-1, 1, 2)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-6)
    rays = cv2.undistortPoints(
        pixels, camera.camera_matrix, camera.dist, None, None, None, criteria
    )
    return rays.reshape(height, width, 2)


def render_view(
    texture: Texture,
    rays: np.ndarray,
    rvec: np.ndarray,
    tvec: np.ndarray,
    background: int = 70,
) -> np.ndarray:
    """The texture plane (z = 0, texture origin at its top-left pixel) seen by the camera."""
    rotation, _ = cv2.Rodrigues(np.asarray(rvec, np.float64))
    plane_to_ray = np.column_stack([rotation[:, 0], rotation[:, 1], np.ravel(tvec)])
    ray_to_plane = np.linalg.inv(plane_to_ray)
    x, y = rays[..., 0], rays[..., 1]
    hx = ray_to_plane[0, 0] * x + ray_to_plane[0, 1] * y + ray_to_plane[0, 2]
    hy = ray_to_plane[1, 0] * x + ray_to_plane[1, 1] * y + ray_to_plane[1, 2]
    hw = ray_to_plane[2, 0] * x + ray_to_plane[2, 1] * y + ray_to_plane[2, 2]
    # Rays that meet the plane behind the camera (hw <= 0) must not pick texture pixels.
    behind = hw <= 1e-9
    hw = np.where(behind, 1.0, hw)
    scale = 1.0 / texture.metres_per_px
    map_x = (hx / hw * scale).astype(np.float32)
    map_y = (hy / hw * scale).astype(np.float32)
    map_x[behind] = -1e6
    return cv2.remap(
        texture.image,
        map_x,
        map_y,
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=background,
    )


def random_pose(
    rng: np.random.Generator,
    camera: PinholeCamera,
    plane_size_m: tuple[float, float],
    max_tilt_deg: float = 45.0,
    margin_px: float = 20.0,
) -> tuple[np.ndarray, np.ndarray]:
    """A random plane pose (rvec, tvec) whose whole plane rectangle lands inside the image."""
    width, height = camera.size
    pw, ph = plane_size_m
    corners = np.array([[0, 0, 0], [pw, 0, 0], [pw, ph, 0], [0, ph, 0]], np.float64)
    centre = np.array([pw / 2, ph / 2, 0.0])
    fx = float(camera.camera_matrix[0, 0])
    for _ in range(1000):
        tilt = np.radians(rng.uniform(-max_tilt_deg, max_tilt_deg, size=2))
        spin = rng.uniform(-np.pi, np.pi)
        rotation = (
            cv2.Rodrigues(np.array([tilt[0], 0.0, 0.0]))[0]
            @ cv2.Rodrigues(np.array([0.0, tilt[1], 0.0]))[0]
            @ cv2.Rodrigues(np.array([0.0, 0.0, spin]))[0]
        )
        fill = rng.uniform(0.35, 0.8)  # share of the image width the board spans
        distance = fx * max(pw, ph) / (fill * width)
        target = np.array(
            [rng.uniform(-0.35, 0.35) * width / fx, rng.uniform(-0.35, 0.35) * height / fx, 1.0]
        )
        tvec = target * distance - rotation @ centre
        rvec = cv2.Rodrigues(rotation)[0].ravel()
        camera_points = corners @ rotation.T + tvec
        if (camera_points[:, 2] < 0.05).any():
            continue
        pixels, _ = cv2.projectPoints(corners, rvec, tvec, camera.camera_matrix, camera.dist)
        pixels = pixels.reshape(-1, 2)
        inside = (
            (pixels[:, 0] > margin_px).all()
            and (pixels[:, 0] < width - margin_px).all()
            and (pixels[:, 1] > margin_px).all()
            and (pixels[:, 1] < height - margin_px).all()
        )
        if inside:
            return rvec, tvec
    raise RuntimeError("no pose keeps the board inside the image; the camera view is too narrow")


def degrade(
    image: np.ndarray, rng: np.random.Generator, blur_sigma: float, noise_sigma: float
) -> np.ndarray:
    """Gaussian blur then additive Gaussian noise, as a real sensor would add."""
    out = image
    if blur_sigma > 0:
        out = cv2.GaussianBlur(out, (0, 0), blur_sigma)
    if noise_sigma > 0:
        noisy = out.astype(np.float32) + rng.normal(0.0, noise_sigma, out.shape)
        out = np.clip(noisy, 0, 255).astype(np.uint8)
    return out


def write_views(
    folder,
    texture: Texture,
    camera: PinholeCamera,
    count: int,
    seed: int = 0,
    blur_sigma: tuple[float, float] = (0.4, 1.2),
    noise_sigma: float = 2.0,
    max_tilt_deg: float = 45.0,
) -> list:
    """Render `count` random views of `texture` as NNN.jpg into `folder`; return the paths."""
    from pathlib import Path

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    rays = undistorted_rays(camera)
    height, width = texture.image.shape[:2]
    plane = (width * texture.metres_per_px, height * texture.metres_per_px)
    paths = []
    for index in range(count):
        rvec, tvec = random_pose(rng, camera, plane, max_tilt_deg)
        view = render_view(texture, rays, rvec, tvec)
        view = degrade(view, rng, float(rng.uniform(*blur_sigma)), noise_sigma)
        path = folder / f"{index:03d}.jpg"
        cv2.imwrite(str(path), view, [cv2.IMWRITE_JPEG_QUALITY, 92])
        paths.append(path)
    return paths
