"""Pick a diverse subset of views: board positions spread over the image, scales and tilts."""

from __future__ import annotations

import cv2
import numpy as np


def view_features(
    image_points: np.ndarray, object_points: np.ndarray, image_size: tuple[int, int]
) -> np.ndarray:
    """Five numbers per view: centre x, centre y, apparent size, tilt about x, tilt about y.

    Tilt is read from the board->image homography: a board tilted about its y axis looks larger
    on one side, so the log ratio of the local scale at its left and right edges measures it.
    """
    width, height = image_size
    points = image_points.reshape(-1, 2).astype(np.float64)
    board = object_points.reshape(-1, 3)[:, :2].astype(np.float64)
    centre = points.mean(axis=0) / (width, height)
    hull = cv2.convexHull(points.astype(np.float32))
    size = np.sqrt(cv2.contourArea(hull) / (width * height))
    homography, _ = cv2.findHomography(board, points)
    if homography is None:
        return np.array([*centre, size, 0.0, 0.0])
    (x0, y0), (x1, y1) = board.min(axis=0), board.max(axis=0)
    xm, ym = (x0 + x1) / 2, (y0 + y1) / 2

    def scale_at(x: float, y: float) -> float:
        """Local linear magnification at board point (x, y), up to a constant: 1 / |w|."""
        return 1.0 / max(abs(float(homography[2] @ (x, y, 1.0))), 1e-12)

    tilt_y = np.log(scale_at(x1, ym) / scale_at(x0, ym))
    tilt_x = np.log(scale_at(xm, y1) / scale_at(xm, y0))
    return np.array([*centre, size, tilt_x, tilt_y])


def select_diverse(features: np.ndarray, count: int) -> list[int]:
    """Indices of `count` views by farthest-point sampling on standardized features."""
    total = len(features)
    if count >= total:
        return list(range(total))
    spread = features.std(axis=0)
    scaled = (features - features.mean(axis=0)) / np.where(spread > 1e-12, spread, 1.0)
    # Start from the most typical view, then keep adding the one farthest from all chosen so far.
    chosen = [int(np.argmin(np.linalg.norm(scaled, axis=1)))]
    nearest = np.linalg.norm(scaled - scaled[chosen[0]], axis=1)
    while len(chosen) < count:
        pick = int(np.argmax(nearest))
        chosen.append(pick)
        nearest = np.minimum(nearest, np.linalg.norm(scaled - scaled[pick], axis=1))
    return sorted(chosen)
