"""Region search in one detector call: crops packed side by side into a reused mosaic image.

ArucoDetector has a fixed cost per call (thresholding, contour pass, ~0.5–1 ms even for a small
image), so searching ten regions one by one costs more than one half-size full search. Packing
the regions into one mosaic pays that cost once, on a fraction of the pixels.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

_GAP = 6  # px of flat grey between crops, so no quad can span two of them
_FILL = 128


class Mosaic:
    """Packs image regions into one buffer and maps points back to the source image."""

    def __init__(self) -> None:
        """Start with no buffer; it grows to the largest mosaic needed and is reused."""
        self._buffer = np.empty((0, 0), np.uint8)
        self._placements: list[tuple[int, int, int, int, int, int]] = []

    def pack(self, image: np.ndarray, regions: Sequence[tuple[int, int, int, int]]) -> np.ndarray:
        """Copy `regions` (x0, y0, x1, y1) of `image` into shelves; return the mosaic view."""
        order = sorted(
            range(len(regions)), key=lambda i: regions[i][3] - regions[i][1], reverse=True
        )
        area = sum((r[2] - r[0] + _GAP) * (r[3] - r[1] + _GAP) for r in regions)
        widest = max((r[2] - r[0] for r in regions), default=0) + 2 * _GAP
        width = max(widest, int(np.sqrt(area) * 1.3) + 2 * _GAP)
        self._placements = []
        x = y = _GAP
        shelf = 0
        for i in order:
            x0, y0, x1, y1 = regions[i]
            w, h = x1 - x0, y1 - y0
            if x + w + _GAP > width:
                x, y, shelf = _GAP, y + shelf + _GAP, 0
            self._placements.append((x, y, w, h, x0, y0))
            x += w + _GAP
            shelf = max(shelf, h)
        height = y + shelf + _GAP
        if self._buffer.shape[0] < height or self._buffer.shape[1] < width:
            self._buffer = np.empty(
                (max(height, self._buffer.shape[0]), max(width, self._buffer.shape[1])), np.uint8
            )
        view = self._buffer[:height, :width]
        view.fill(_FILL)
        for mx, my, w, h, x0, y0 in self._placements:
            view[my : my + h, mx : mx + w] = image[y0 : y0 + h, x0 : x0 + w]
        return view

    def to_source(self, points: np.ndarray) -> np.ndarray | None:
        """Map (4, 2) mosaic corners back to the source image; None if they span two crops."""
        centre = points.mean(axis=0)
        for mx, my, w, h, x0, y0 in self._placements:
            if mx <= centre[0] < mx + w and my <= centre[1] < my + h:
                inside = (
                    (points[:, 0] >= mx - 1)
                    & (points[:, 0] <= mx + w)
                    & (points[:, 1] >= my - 1)
                    & (points[:, 1] <= my + h)
                )
                if not inside.all():
                    return None
                return points + np.array([x0 - mx, y0 - my], dtype=np.float64)
        return None
