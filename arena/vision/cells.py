"""A marker's cells read from the image where a quad puts it: whether a marker followed from one
frame to the next without the detector is still the marker it was.

Each cell is read at its centre (bilinear, through the quad's homography), against the black of
the marker's border and the white just outside it: a quad that slid onto other edges, a marker
covered by a hand or a different marker in its place reads wrong and goes back to the search.
"""

from __future__ import annotations

import cv2
import numpy as np

# Brightness the white margin must have over the black border (8-bit levels): below it the
# cells cannot be told apart reliably and the detector, which thresholds locally, decides.
MIN_CONTRAST = 24.0
_MARGIN_CELLS = 0.35  # where the white margin is read, outside the black border
_BORDER_ERRORS = 1  # border cells allowed to read white (a glint, a speck of dust)


class CellReader:
    """Reads quads of one dictionary's markers (TL, TR, BR, BL corners of the black square)."""

    def __init__(self, dictionary: cv2.aruco.Dictionary) -> None:
        self._dictionary = dictionary
        self._size = dictionary.markerSize
        cells = self._size + 2
        centre = np.arange(cells) + 0.5
        u, v = np.meshgrid(centre, centre)  # row-major: v is the row
        grid = np.stack([u.ravel(), v.ravel()], axis=1)
        outside = np.concatenate(
            [
                np.stack([centre, np.full(cells, -_MARGIN_CELLS)], axis=1),
                np.stack([centre, np.full(cells, cells + _MARGIN_CELLS)], axis=1),
                np.stack([np.full(cells, -_MARGIN_CELLS), centre], axis=1),
                np.stack([np.full(cells, cells + _MARGIN_CELLS), centre], axis=1),
            ]
        )
        points = np.concatenate([grid, outside])  # (P, 2) in cell units
        self._points = np.concatenate([points, np.ones((len(points), 1))], axis=1)  # homogeneous
        ring = np.zeros((cells, cells), bool)
        ring[[0, -1], :] = ring[:, [0, -1]] = True
        self._border = ring.ravel()
        self._inner = ~self._border
        self._cells = cells
        self._square = np.array([[0, 0], [cells, 0], [cells, cells], [0, cells]], np.float32)
        self._bits: dict[int, np.ndarray] = {}

    def reads_as(self, gray: np.ndarray, quads: np.ndarray, ids: list[int]) -> np.ndarray:
        """Per (M, 4, 2) quad: whether its cells read exactly as marker `ids[i]`, upright."""
        if not ids:
            return np.zeros(0, bool)
        homographies = np.array(
            [cv2.getPerspectiveTransform(self._square, q.astype(np.float32)) for q in quads]
        )
        mapped = np.einsum("mij,pj->mpi", homographies, self._points)
        xy = (mapped[..., :2] / mapped[..., 2:]).astype(np.float32)  # (M, P, 2)
        values = cv2.remap(
            gray, xy[..., 0], xy[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        ).astype(np.float64)
        n = self._cells * self._cells
        cells, margin = values[:, :n], values[:, n:]
        black = _middle(cells[:, self._border])
        white = _middle(margin)
        threshold = (black + white) / 2.0
        light = cells > threshold[:, None]
        border_ok = light[:, self._border].sum(axis=1) <= _BORDER_ERRORS
        expected = np.array([self._expected(i) for i in ids])  # (M, size*size)
        bits_ok = np.all(light[:, self._inner] == expected, axis=1)
        ok: np.ndarray = (white - black >= MIN_CONTRAST) & border_ok & bits_ok
        return ok

    def _expected(self, marker_id: int) -> np.ndarray:
        """The marker's inner cells, upright, row by row (True: white)."""
        bits = self._bits.get(marker_id)
        if bits is None:
            packed = self._dictionary.bytesList[marker_id].reshape(1, -1, 4)
            bits = cv2.aruco.Dictionary.getBitsFromByteList(packed, self._size).ravel() > 0
            self._bits[marker_id] = bits
        return bits


def _middle(values: np.ndarray) -> np.ndarray:
    """Each row's middle value (its median, near enough; np.median's machinery costs more than
    the sort of a few dozen values)."""
    middle: np.ndarray = np.sort(values, axis=1)[:, values.shape[1] // 2]
    return middle
