"""The edge fit's inner loops, compiled with numba: profile maps, edge offsets, line fits.

The profiles themselves are sampled by one cv2.remap call between them. The numpy version built
(markers, 4, samples, profile, 2) arrays in float64 and took about 4 ms a 1080p frame for ten
robots' two passes; these loops do the same arithmetic per profile without the temporaries.

`make setup` compiles them ahead of time (arena.vision.edge_kernels_aot), which arena.vision.edges
loads without numba; without that build numba compiles them at their first use, once per machine
(its cache beside this file), and loads them in every process after: about 1.3 s of CPU, which
was half of what a 200-frame `arena track` cost.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
import numpy.typing as npt
from numba import njit

F = TypeVar("F", bound=Callable[..., Any])
Floats = npt.NDArray[np.float64]
Bools = npt.NDArray[np.bool_]
Pixels = npt.NDArray[Any]  # uint8 grey levels (what cv2.remap returns is not typed finer)

MIN_CONTRAST = 20.0  # grey levels between the black border and the white margin, at least
MIN_POINTS = 6  # edge points a side's line fit needs


def compiled(function: F) -> F:
    """Numba's njit (cached, without the GIL), keeping the function's type."""
    return cast(F, njit(cache=True, nogil=True)(function))


@compiled
def _side(quads: Floats, m: int, s: int) -> tuple[float, float, float, float, float, float]:
    """Side s of quad m: its start and end point and its outward unit normal."""
    sx, sy = quads[m, s, 0], quads[m, s, 1]
    ex, ey = quads[m, (s + 1) % 4, 0], quads[m, (s + 1) % 4, 1]
    cx = (quads[m, 0, 0] + quads[m, 1, 0] + quads[m, 2, 0] + quads[m, 3, 0]) / 4.0
    cy = (quads[m, 0, 1] + quads[m, 1, 1] + quads[m, 2, 1] + quads[m, 3, 1]) / 4.0
    length = math.sqrt((ex - sx) * (ex - sx) + (ey - sy) * (ey - sy))
    nx, ny = (ey - sy) / length, -((ex - sx) / length)
    if ((sx + ex) / 2 - cx) * nx + ((sy + ey) / 2 - cy) * ny < 0:
        nx, ny = -nx, -ny
    return sx, sy, ex, ey, nx, ny


@compiled
def profile_maps(
    quads: Floats, reach: Floats, half_count: int, frac: Floats
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    """cv2.remap maps (M * 4 * S, K) of the profiles across each side's edge.

    Per sample along a side, a profile of K = 2 * half_count + 1 points runs along the outward
    normal, `reach` px either way.
    """
    m_count, samples, k_count = quads.shape[0], frac.shape[0], 2 * half_count + 1
    map_x = np.empty((m_count * 4 * samples, k_count), np.float32)
    map_y = np.empty((m_count * 4 * samples, k_count), np.float32)
    for m in range(m_count):
        step = reach[m] / half_count
        for s in range(4):
            sx, sy, ex, ey, nx, ny = _side(quads, m, s)
            for i in range(samples):
                bx, by = sx + (ex - sx) * frac[i], sy + (ey - sy) * frac[i]
                row = (m * 4 + s) * samples + i
                for k in range(k_count):
                    offset = (k - half_count) * step
                    map_x[row, k] = bx + nx * offset
                    map_y[row, k] = by + ny * offset
    return map_x, map_y


@compiled
def edge_points(
    profiles: Pixels, quads: Floats, reach: Floats, half_count: int, frac: Floats
) -> tuple[Floats, Bools]:
    """Each side's outer-edge points (M, 4, S, 2) from its sampled `profiles`, and which of them
    are usable.

    For a profile rising from `lo` (black border) to `hi` (white margin), the integral of
    (p - lo) / (hi - lo) over [-r, r] is r - edge: unlike a thresholded gradient peak it does
    not depend on where the edge falls between pixels. lo and hi are per side (median over the
    side's profiles of their end samples), which keeps them out of the per-sample noise.
    """
    m_count, samples, k_count = quads.shape[0], frac.shape[0], 2 * half_count + 1
    tail = max(k_count // 4, 2)
    points = np.zeros((m_count, 4, samples, 2))
    ok = np.zeros((m_count, 4, samples), np.bool_)
    lows = np.empty(samples)
    highs = np.empty(samples)
    for m in range(m_count):
        step = reach[m] / half_count
        for s in range(4):
            first = (m * 4 + s) * samples
            prof = profiles[first : first + samples].astype(np.float64)
            for i in range(samples):
                lows[i] = prof[i, :tail].mean()
                highs[i] = prof[i, k_count - tail :].mean()
            lo, hi = np.median(lows), np.median(highs)
            contrast = hi - lo
            if not contrast > MIN_CONTRAST:
                continue
            sx, sy, ex, ey, nx, ny = _side(quads, m, s)
            for i in range(samples):
                total = 0.0
                for k in range(k_count):
                    total += (prof[i, k] - lo) / contrast
                edge = reach[m] - step * (total - 0.5)
                if abs(edge) < reach[m]:
                    bx, by = sx + (ex - sx) * frac[i], sy + (ey - sy) * frac[i]
                    points[m, s, i, 0] = bx + nx * edge
                    points[m, s, i, 1] = by + ny * edge
                    ok[m, s, i] = True
    return points, ok


@compiled
def fit_lines(points: Floats, valid: Bools) -> tuple[Floats, Floats, Bools]:
    """Total-least-squares lines through (M, 4, S, 2) points, with one outlier rejection pass.

    Returns per side a point, a unit direction and whether enough points were used.
    """
    m_count = points.shape[0]
    centre = np.zeros((m_count, 4, 2))
    direction = np.zeros((m_count, 4, 2))
    fitted = np.zeros((m_count, 4), np.bool_)
    for m in range(m_count):
        for s in range(4):
            fitted[m, s] = _fit_side(points[m, s], valid[m, s], centre[m, s], direction[m, s])
    return centre, direction, fitted


@compiled
def _fit_side(points: Floats, valid: Bools, centre: Floats, direction: Floats) -> bool:
    """One side's line into `centre` and `direction`; whether it rests on enough points."""
    samples = points.shape[0]
    weight = valid.copy()
    resid = np.empty(samples)
    for _ in range(2):
        used = max(weight.sum(), 1)
        px = py = 0.0
        for i in range(samples):
            if weight[i]:
                px += points[i, 0]
                py += points[i, 1]
        px /= used
        py /= used
        sxx = syy = sxy = 0.0
        for i in range(samples):
            if weight[i]:
                dx, dy = points[i, 0] - px, points[i, 1] - py
                sxx += dx * dx
                syy += dy * dy
                sxy += dx * dy
        angle = 0.5 * math.atan2(2 * sxy, sxx - syy)  # principal axis of the scatter
        ux, uy = math.cos(angle), math.sin(angle)
        for i in range(samples):
            resid[i] = abs(-(points[i, 0] - px) * uy + (points[i, 1] - py) * ux)
        ranked = np.sort(resid[weight])
        # Median |residual| of the used points (none used: keep everything, nothing to fit).
        spread = 1.4826 * ranked[(len(ranked) - 1) // 2] + 0.02 if len(ranked) else 1e9
        for i in range(samples):
            weight[i] = weight[i] and resid[i] <= 3.0 * spread
        centre[0], centre[1] = px, py
        direction[0], direction[1] = ux, uy
    return weight.sum() >= MIN_POINTS
