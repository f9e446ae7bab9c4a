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

    def quads_to_source(self, quads: np.ndarray) -> list[np.ndarray | None]:
        """Map (N, 4, 2) mosaic quads back to the source image, all at once: each shifted by the
        crop its centre lies in, None where its corners leave that crop (it spans two)."""
        if not len(quads) or not self._placements:
            return [None] * len(quads)
        place = np.array(self._placements, np.float64)  # (P, 6): mx, my, w, h, x0, y0
        mx, my, w, h = place[:, 0], place[:, 1], place[:, 2], place[:, 3]
        centre = quads.mean(axis=1)  # (N, 2)
        holds = (
            (mx <= centre[:, 0, None])
            & (centre[:, 0, None] < mx + w)
            & (my <= centre[:, 1, None])
            & (centre[:, 1, None] < my + h)
        )  # (N, P)
        xs, ys = quads[:, :, 0, None], quads[:, :, 1, None]  # (N, 4, 1)
        within = (xs >= mx - 1) & (xs <= mx + w) & (ys >= my - 1) & (ys <= my + h)
        inside = np.all(within, axis=1)  # (N, P): all four corners in the crop
        out: list[np.ndarray | None] = []
        for quad, crops, whole in zip(quads, holds, inside, strict=True):
            found = np.flatnonzero(crops)
            if not len(found) or not whole[found[0]]:
                out.append(None)  # in no crop's centre area, or spanning two crops
                continue
            cx, cy, _, _, x0, y0 = self._placements[found[0]]
            out.append(quad + np.array([x0 - cx, y0 - cy], dtype=np.float64))
        return out
