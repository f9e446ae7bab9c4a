"""Marker corners from straight-line fits to the four outer edges (subpixel, noise-averaging).

cornerSubPix looks at a small window around each corner; on a noisy, blurred frame that leaves
0.1–0.3 px of error per corner. Here each side's outer edge is measured at many points along it,
a line is fitted to each side and the corners are the intersections of adjacent lines, so the
noise of hundreds of pixels is averaged. All markers of a frame are sampled with one
`cv2.remap` call and fitted with array operations (no per-marker Python loop).
"""

from __future__ import annotations

import cv2
import numpy as np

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
    quads = np.asarray(quads, dtype=np.float64).reshape(-1, 4, 2)
    out = quads.copy()
    if len(quads) == 0:
        return out
    sides = np.linalg.norm(quads - np.roll(quads, -1, axis=1), axis=2)  # (M, 4)
    cell = sides.mean(axis=1) / cells  # (M,)
    # Profile half-length: inside the one-cell black border, never reaching the data bits.
    reach = np.clip(0.7 * cell, 2.5, 12.0)
    half_count = int(np.ceil(reach.max() / _MAX_STEP))
    step = reach / half_count  # (M,) every marker gets the same number of samples
    offsets = np.arange(-half_count, half_count + 1)[None, :] * step[:, None]  # (M, K)
    start, end = quads, np.roll(quads, -1, axis=1)
    direction = (end - start) / sides[..., None]
    normal = np.stack([direction[..., 1], -direction[..., 0]], axis=-1)
    outward = np.sum(((start + end) / 2 - quads.mean(axis=1, keepdims=True)) * normal, axis=-1)
    normal[outward < 0] *= -1
    frac = np.linspace(*_SPAN, samples)
    base = start[:, :, None, :] + (end - start)[:, :, None, :] * frac[None, None, :, None]
    pts = base[:, :, :, None, :] + normal[:, :, None, None, :] * offsets[:, None, None, :, None]
    # (M, 4, S, K, 2) -> one remap of a (M*4*S, K) map (remap wants each side < 32767)
    flat = pts.reshape(-1, offsets.shape[1], 2).astype(np.float32)
    prof = cv2.remap(
        gray, flat[..., 0], flat[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
    prof = prof.reshape(pts.shape[:4]).astype(np.float32)
    edge, ok = _edge_offsets(prof, reach, step)
    points = base + normal[:, :, None, :] * np.where(ok, edge, 0.0)[..., None]
    centre, line_dir, fitted = _fit_lines(points, ok)
    new = _intersect(centre[:, [3, 0, 1, 2]], line_dir[:, [3, 0, 1, 2]], centre, line_dir)
    good = fitted.all(axis=1) & np.all(np.isfinite(new), axis=(1, 2))
    moved = np.max(
        np.linalg.norm(np.where(good[:, None, None], new, quads) - quads, axis=2), axis=1
    )
    good &= (cell >= MIN_CELL_PX) & (moved < 0.75 * cell)
    out[good] = new[good]
    return out


def _edge_offsets(
    prof: np.ndarray, reach: np.ndarray, step: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Edge position along each profile by the area method, and which profiles are usable.

    For a profile rising from `lo` (black border) to `hi` (white margin), the integral of
    (p - lo) / (hi - lo) over [-r, r] is r - edge. Unlike a thresholded gradient peak it does
    not depend on where the edge falls between pixels. lo and hi are per side (median over the
    side's profiles of their end samples), which keeps them out of the per-sample noise.
    """
    tail = max(prof.shape[-1] // 4, 2)
    lo = np.median(prof[..., :tail].mean(axis=-1), axis=-1)[..., None]  # (M, 4, 1)
    hi = np.median(prof[..., -tail:].mean(axis=-1), axis=-1)[..., None]
    contrast = hi - lo
    with np.errstate(invalid="ignore", divide="ignore"):
        q = (prof - lo[..., None]) / contrast[..., None]
    area = step[:, None, None] * (q.sum(axis=-1) - 0.5)
    edge = reach[:, None, None] - area
    ok = np.isfinite(edge) & (contrast > 20.0) & (np.abs(edge) < reach[:, None, None])
    return edge, ok


def _fit_lines(points: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Total-least-squares lines through (M, 4, S, 2) points, with one outlier rejection pass.

    Returns per side a point, a unit direction and whether enough points were used.
    """
    weight = valid.astype(np.float64)
    for _ in range(2):
        count = weight.sum(axis=-1)
        safe = np.maximum(count, 1.0)[..., None]
        centre = (weight[..., None] * points).sum(axis=-2) / safe
        d = points - centre[..., None, :]
        sxx = (weight * d[..., 0] ** 2).sum(axis=-1)
        syy = (weight * d[..., 1] ** 2).sum(axis=-1)
        sxy = (weight * d[..., 0] * d[..., 1]).sum(axis=-1)
        angle = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # principal axis of the 2x2 scatter
        direction = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        resid = d[..., 0] * -direction[..., 1:2] + d[..., 1] * direction[..., 0:1]
        # Median |residual| of the used points: sort with unused ones pushed to the end.
        ranked = np.sort(np.where(weight > 0, np.abs(resid), np.inf), axis=-1)
        middle = np.maximum(count.astype(int) - 1, 0)[..., None] // 2
        spread = 1.4826 * np.take_along_axis(ranked, middle, axis=-1)[..., 0] + 0.02
        spread = np.where(np.isfinite(spread), spread, 1e9)  # sides with no valid point
        weight = weight * (np.abs(resid) <= 3.0 * spread[..., None])
    return centre, direction, weight.sum(axis=-1) >= 6


def _intersect(p: np.ndarray, u: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Intersections of lines (p + s u) and (q + t v), elementwise; NaN where parallel."""
    det = u[..., 0] * -v[..., 1] + u[..., 1] * v[..., 0]
    rhs = q - p
    with np.errstate(invalid="ignore", divide="ignore"):
        s = (rhs[..., 0] * -v[..., 1] + rhs[..., 1] * v[..., 0]) / det
    s = np.where(np.abs(det) < 1e-9, np.nan, s)
    return p + s[..., None] * u
