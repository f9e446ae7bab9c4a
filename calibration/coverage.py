"""Which parts of the image the board has covered: a coarse grid and its text map."""

from __future__ import annotations

from collections.abc import Iterable

import cv2
import numpy as np

GRID = (8, 6)


def coverage_grid(
    point_sets: Iterable[np.ndarray], image_size: tuple[int, int], grid: tuple[int, int] = GRID
) -> np.ndarray:
    """Boolean (rows, cols) grid: True where some view's board hull overlaps the cell."""
    width, height = image_size
    cols, rows = grid
    # Rasterise each board hull at 8 px per cell, then pool per cell.
    fine = np.zeros((rows * 8, cols * 8), np.uint8)
    scale = np.array([cols * 8 / width, rows * 8 / height])
    for points in point_sets:
        hull = cv2.convexHull((points.reshape(-1, 2) * scale).astype(np.int32))
        cv2.fillConvexPoly(fine, hull, 1)
    return fine.reshape(rows, 8, cols, 8).max(axis=(1, 3)).astype(bool)


def coverage_map(grid: np.ndarray) -> str:
    """The grid as text lines: `#` covered, `.` not yet."""
    return "\n".join("".join("#" if cell else "." for cell in row) for row in grid)


def coverage_share(grid: np.ndarray) -> float:
    """Fraction of cells covered."""
    return float(grid.mean()) if grid.size else 0.0
