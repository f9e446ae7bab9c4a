"""Finding painted landmarks in first-person frames and screenshots (shared by the FPV tests)."""

from __future__ import annotations

import math

import cv2
import numpy as np

from arena.model.fpv import CameraMount, Intrinsics, project_world_points
from arena.model.types import Pose2D


def colour_mask(image: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    """Pixels close in hue to a saturated BGR colour (robust to noise and JPEG chroma blur)."""
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV).astype(int)
    want = cv2.cvtColor(np.uint8([[colour]]), cv2.COLOR_BGR2HSV)[0, 0].astype(int)
    hue = np.abs(hsv[..., 0] - want[0])
    hue = np.minimum(hue, 180 - hue)
    return (hue < 12) & (hsv[..., 1] > 110) & (hsv[..., 2] > 80)


def centroid(mask: np.ndarray) -> np.ndarray:
    """The centroid (x, y) of a binary mask, which must hold a visible blob."""
    m = cv2.moments(mask.astype(np.uint8), binaryImage=True)
    assert m["m00"] > 20, "the landmark is not in the image"
    return np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])


def view_intrinsics(stream: Intrinsics, width: int, height: int) -> Intrinsics:
    """The player view's undistorted pinhole: the stream scaled to cover width x height, centred
    (web/play/camera.js `viewIntrinsics`), without lens distortion."""
    scale = max(width / stream.width, height / stream.height)
    ox, oy = (width - scale * stream.width) / 2, (height - scale * stream.height) / 2
    cx = scale * (stream.cx + 0.5) - 0.5 + ox
    cy = scale * (stream.cy + 0.5) - 0.5 + oy
    return Intrinsics(stream.fx * scale, stream.fy * scale, cx, cy, width, height)


def polygon_area_centroid(pixels: np.ndarray) -> tuple[float, np.ndarray]:
    """The area and the area centroid (x, y) of a closed polygon (N x 2 pixels, either winding).

    Exact, unlike the centroid of a rasterised mask: a shape seen from 4.5 cm above the floor is
    a flat sliver whose pointed ends a rasteriser fills a pixel row more or less at random, which
    moved a mask's centroid up to 2 px sideways.
    """
    x, y = pixels[:, 0], pixels[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2
    return abs(area), np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6 * area)


def expected_centroid(
    outlines: list[np.ndarray], pose: Pose2D, mount: CameraMount, view: Intrinsics
) -> np.ndarray | None:
    """Centroid of the (disjoint) floor outlines projected into the view; None unless wholly
    inside it."""
    weighted, total = np.zeros(2), 0.0
    for outline in outlines:
        world = np.column_stack([outline, np.zeros(len(outline))])
        pixels = project_world_points(world, pose, mount, view, False)
        inside = (
            (pixels[:, 0] > 4) & (pixels[:, 0] < view.width - 5) & (pixels[:, 1] < view.height - 5)
        )
        if not np.all(np.isfinite(pixels)) or not inside.all():
            return None
        area, centre = polygon_area_centroid(pixels)
        weighted, total = weighted + area * centre, total + area
    return weighted / total


def disc(x: float, y: float, radius: float) -> list[np.ndarray]:
    """A disc's floor outline."""
    angles = np.linspace(0, 2 * math.pi, 256, endpoint=False)
    return [np.column_stack([x + radius * np.cos(angles), y + radius * np.sin(angles)])]


def near(point: np.ndarray, radius: int, shape: tuple[int, int]) -> np.ndarray:
    """A mask of the pixels of an image of `shape` within a square window around `point`."""
    mask = np.zeros(shape, bool)
    x, y = (round(float(v)) for v in point)
    mask[max(y - radius, 0) : y + radius + 1, max(x - radius, 0) : x + radius + 1] = True
    return mask
