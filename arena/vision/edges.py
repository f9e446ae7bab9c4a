"""Marker corners from straight-line fits to the four outer edges (subpixel, noise-averaging).

cornerSubPix looks at a small window around each corner; on a noisy, blurred frame that leaves
0.1–0.3 px of error per corner. Here every side's outer edge is measured at many points along
it (the centroid of the dark-to-bright gradient across the edge), a line is fitted to each side
and the corners are the intersections of adjacent lines, so the noise of hundreds of pixels is
averaged. All markers of a frame are sampled with one `cv2.remap` call.
"""

from __future__ import annotations

import cv2
import numpy as np

_SAMPLES = 24  # points along each side
_SPAN = (0.14, 0.86)  # the part of a side used (away from the corners)
_STEP = 0.5  # px between profile samples across the edge
# Below this cell size the profile cannot reach the flat black and white levels on both sides
# of a real (blurred) edge, and the area method loses to cornerSubPix: such quads are kept.
MIN_CELL_PX = 6.0


def refine_by_edges(gray: np.ndarray, quads: np.ndarray, cells: int) -> np.ndarray:
    """Refined (M, 4, 2) corners for (M, 4, 2) quads (TL, TR, BR, BL) of `cells`-cell markers.

    A quad whose fit fails, whose cells are under MIN_CELL_PX or whose corner would move by more
    than a third of a cell keeps its input.
    """
    quads = np.asarray(quads, dtype=np.float64).reshape(-1, 4, 2)
    if len(quads) == 0:
        return quads.copy()
    sides = np.linalg.norm(quads - np.roll(quads, -1, axis=1), axis=2)  # (M, 4)
    cell = sides.mean(axis=1) / cells  # (M,)
    # Profile half-length: inside the one-cell black border, never reaching the data bits.
    reach = np.clip(0.7 * cell, 2.5, 12.0)
    steps = int(np.ceil(reach.max() / _STEP))
    offsets = np.arange(-steps, steps + 1) * _STEP  # (K,)
    start, end = quads, np.roll(quads, -1, axis=1)
    direction = (end - start) / sides[..., None]
    centre = quads.mean(axis=1, keepdims=True)
    normal = np.stack([direction[..., 1], -direction[..., 0]], axis=-1)
    mid = (start + end) / 2
    flip = np.sum((mid - centre) * normal, axis=-1) < 0
    normal[flip] *= -1  # outward
    frac = np.linspace(*_SPAN, _SAMPLES)
    base = start[:, :, None, :] + (end - start)[:, :, None, :] * frac[None, None, :, None]
    pts = base[:, :, :, None, :] + normal[:, :, None, None, :] * offsets[None, None, None, :, None]
    # (M, 4, S, K, 2) -> one remap of a (M*4*S, K) map (remap wants each side < 32767)
    flat = pts.reshape(-1, len(offsets), 2).astype(np.float32)
    prof = cv2.remap(
        gray, flat[..., 0], flat[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
    prof = prof.reshape(pts.shape[:4]).astype(np.float32)
    # The edge offset by the area method: for a profile rising from `lo` (black border) to `hi`
    # (white margin), the integral of (p - lo) / (hi - lo) over [-r, r] is r - edge. Unlike a
    # thresholded gradient peak it does not depend on where the edge falls between pixels.
    inside = np.abs(offsets)[None, :] <= reach[:, None] + 1e-9  # (M, K)
    count = inside.sum(axis=1)  # samples per profile, odd, centred on 0
    tail = np.maximum(count // 4, 2)
    first = (len(offsets) - count) // 2
    lo = np.empty(prof.shape[:3], np.float32)
    hi = np.empty(prof.shape[:3], np.float32)
    area = np.empty(prof.shape[:3], np.float32)
    for m in range(len(quads)):
        p = prof[m, :, :, first[m] : first[m] + count[m]]
        lo[m] = np.median(p[..., : tail[m]].mean(axis=-1), axis=-1, keepdims=True)
        hi[m] = np.median(p[..., -tail[m] :].mean(axis=-1), axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            q = (p - lo[m][..., None]) / (hi[m] - lo[m])[..., None]
        area[m] = _STEP * (q.sum(axis=-1) - 0.5)
    half = (count - 1) / 2 * _STEP  # the profile's true half-length (a multiple of _STEP)
    edge = half[:, None, None] - area
    ok = np.isfinite(edge) & (hi - lo > 20.0) & (np.abs(edge) < reach[:, None, None])
    points = base + normal[:, :, None, :] * np.nan_to_num(edge)[..., None]
    lines = [[_fit_line(points[m, s], ok[m, s]) for s in range(4)] for m in range(len(quads))]
    out = quads.copy()
    for m in range(len(quads)):
        if any(line is None for line in lines[m]):
            continue
        new = np.array([_intersect(lines[m][(k - 1) % 4], lines[m][k]) for k in range(4)])
        moved = np.max(np.linalg.norm(new - quads[m], axis=1)) if np.all(np.isfinite(new)) else 1e9
        if cell[m] >= MIN_CELL_PX and moved < cell[m] / 3:
            out[m] = new
    return out


def _fit_line(points: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Total least squares line (point, unit direction) with one round of outlier removal."""
    pts = points[valid]
    for _ in range(2):
        if len(pts) < 6:
            return None
        centre = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - centre)
        direction, normal = vt[0], vt[1]
        resid = (pts - centre) @ normal
        spread = 1.4826 * np.median(np.abs(resid - np.median(resid))) + 0.02
        keep = np.abs(resid) <= 3.0 * spread
        if keep.all():
            break
        pts = pts[keep]
    return centre, direction


def _intersect(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Intersection of two lines given as (point, direction)."""
    (p, u), (q, v) = a, b
    det = u[0] * -v[1] - u[1] * -v[0]
    if abs(det) < 1e-9:
        return np.array([np.nan, np.nan])
    rhs = q - p
    s = (rhs[0] * -v[1] - rhs[1] * -v[0]) / det
    return p + s * u
