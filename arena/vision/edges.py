"""Marker corners from straight-line fits to the four outer edges (subpixel, noise-averaging).

cornerSubPix looks at a small window around each corner; on a noisy, blurred frame that leaves
0.1–0.3 px of error per corner. Here each side's outer edge is measured at many points along it,
a line is fitted to each side and the corners are the intersections of adjacent lines, so the
noise of hundreds of pixels is averaged. All markers of a frame are sampled with one
`cv2.remap` call; the profile maps, edge offsets and line fits are numba loops
(arena.vision.edge_kernels).
"""

from __future__ import annotations

import cv2
import numpy as np

from arena.vision.edge_kernels import edge_points, fit_lines, profile_maps

SAMPLES = 40  # points along each side (noise averages over them)
_SPAN = (0.14, 0.86)  # the part of a side used (away from the corners)
_MAX_STEP = 0.5  # px between profile samples across the edge, at most
# Below this cell size the profile cannot reach the flat black and white levels on both sides
# of a real (blurred) edge, and the area method loses to cornerSubPix: such quads are kept.
MIN_CELL_PX = 6.0


def refine_by_edges(
    gray: np.ndarray, quads: np.ndarray, cells: int, samples: int = SAMPLES
) -> np.ndarray:
    """Refined (M, 4, 2) corners for (M, 4, 2) quads (TL, TR, BR, BL) of `cells`-cell markers.

    A quad whose fit fails, whose cells are under MIN_CELL_PX or whose corner would move by more
    than 3/4 of a cell (the profiles reach 0.7 cell) keeps its input.
    """
    quads = np.ascontiguousarray(quads, dtype=np.float64).reshape(-1, 4, 2)
    out = quads.copy()
    if len(quads) == 0:
        return out
    sides = np.linalg.norm(quads - np.roll(quads, -1, axis=1), axis=2)  # (M, 4)
    cell = sides.mean(axis=1) / cells  # (M,)
    # Profile half-length: inside the one-cell black border, never reaching the data bits.
    reach = np.clip(0.7 * cell, 2.5, 12.0)
    half_count = int(np.ceil(reach.max() / _MAX_STEP))  # every marker gets the same count
    frac = np.linspace(*_SPAN, samples)
    map_x, map_y = profile_maps(quads, reach, half_count, frac)
    # One remap of a (M*4*S, K) map (remap wants each side < 32767)
    profiles = cv2.remap(gray, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    points, ok = edge_points(profiles, quads, reach, half_count, frac)
    centre, line_dir, fitted = fit_lines(points, ok)
    new = _intersect(centre[:, [3, 0, 1, 2]], line_dir[:, [3, 0, 1, 2]], centre, line_dir)
    good = fitted.all(axis=1) & np.all(np.isfinite(new), axis=(1, 2))
    moved = np.max(
        np.linalg.norm(np.where(good[:, None, None], new, quads) - quads, axis=2), axis=1
    )
    good &= (cell >= MIN_CELL_PX) & (moved < 0.75 * cell)
    out[good] = new[good]
    return out


def _intersect(p: np.ndarray, u: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Intersections of lines (p + s u) and (q + t v), elementwise; NaN where parallel."""
    det = u[..., 0] * -v[..., 1] + u[..., 1] * v[..., 0]
    rhs = q - p
    with np.errstate(invalid="ignore", divide="ignore"):
        s = (rhs[..., 0] * -v[..., 1] + rhs[..., 1] * v[..., 0]) / det
    s = np.where(np.abs(det) < 1e-9, np.nan, s)
    return p + s[..., None] * u
