"""The tick's inner loops, compiled with numba: separation, keeping off robots and obstacles,
and bullets against obstacles, bounds and zombies (the zombies' own step is in `walk`).

Each loop is a few pair tests per zombie or bullet, so compiled loops beat numpy's many small
array operations by an order of magnitude at these sizes (hundreds of items). They compile once
per machine and argument types (cached beside this file); `arena.game.warm_up(world)` does it
ahead of a game loop's first tick.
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
Ints = npt.NDArray[np.intp]
Bools = npt.NDArray[np.bool_]


def compiled(function: F) -> F:
    """Numba's njit, keeping the function's type for the type checker."""
    return cast(F, njit(cache=True, nogil=True)(function))


@compiled
def separate(x: Floats, y: Floats, radius: Floats) -> None:
    """Push overlapping discs apart, half the overlap each, in place (on top of each other: along x)."""
    n = len(x)
    px = np.zeros(n)
    py = np.zeros(n)
    for i in range(n):
        for j in range(i + 1, n):
            gx, gy = x[i] - x[j], y[i] - y[j]
            reach = radius[i] + radius[j]
            d2 = gx * gx + gy * gy
            if d2 >= reach * reach:
                continue
            d = math.sqrt(d2)
            ux, uy = (gx / d, gy / d) if d > 1e-9 else (1.0, 0.0)
            push = (reach - d) / 2
            px[i] += ux * push
            py[i] += uy * push
            px[j] -= ux * push
            py[j] -= uy * push
    x += px
    y += py


@compiled
def keep_off(x: Floats, y: Floats, reach: Floats, rx: Floats, ry: Floats, margin: float) -> Ints:
    """Move discs that overlap their nearest robot back to `reach` of it, in place.

    Returns, per disc, that robot if the disc touches it (within `margin` of `reach`), else -1.
    """
    touching = np.full(len(x), -1, dtype=np.intp)
    for i in range(len(x)):
        best, nearest = np.inf, -1
        for k in range(len(rx)):
            d2 = (x[i] - rx[k]) ** 2 + (y[i] - ry[k]) ** 2
            if d2 < best:
                best, nearest = d2, k
        if nearest < 0:
            continue
        if best < reach[i] * reach[i]:
            d = math.sqrt(best)
            if d > 1e-9:
                x[i] = rx[nearest] + (x[i] - rx[nearest]) / d * reach[i]
                y[i] = ry[nearest] + (y[i] - ry[nearest]) / d * reach[i]
            best = reach[i] * reach[i]
        if best <= (reach[i] + margin) ** 2:
            touching[i] = nearest
    return touching


@compiled
def push_out(x: Floats, y: Floats, radius: Floats, boxes: Floats, cylinders: Floats) -> None:
    """Move discs out of every obstacle they overlap, in place; two passes settle corners."""
    for i in range(len(x)):
        r = radius[i]
        for _ in range(2):
            moved = False
            for b in range(len(boxes)):
                x0, y0, x1, y1 = boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]
                gx = x[i] - min(max(x[i], x0), x1)
                gy = y[i] - min(max(y[i], y0), y1)
                d2 = gx * gx + gy * gy
                if d2 >= r * r:
                    continue
                moved = True
                if d2 > 0:
                    d = math.sqrt(d2)
                    x[i] += gx / d * (r - d)
                    y[i] += gy / d * (r - d)
                    continue
                exits = (x[i] - x0, x1 - x[i], y[i] - y0, y1 - y[i])  # centre inside: nearest face
                face = 0
                for k in range(1, 4):
                    if exits[k] < exits[face]:
                        face = k
                if face == 0:
                    x[i] = x0 - r
                elif face == 1:
                    x[i] = x1 + r
                elif face == 2:
                    y[i] = y0 - r
                else:
                    y[i] = y1 + r
            for c in range(len(cylinders)):
                cx, cy, reach = cylinders[c, 0], cylinders[c, 1], cylinders[c, 2] + r
                gx, gy = x[i] - cx, y[i] - cy
                d2 = gx * gx + gy * gy
                if d2 >= reach * reach:
                    continue
                moved = True
                d = math.sqrt(d2)
                ux, uy = (gx / d, gy / d) if d > 1e-9 else (1.0, 0.0)
                x[i] = cx + ux * reach
                y[i] = cy + uy * reach
            if not moved:
                break


@compiled
def shoot(
    x0: Floats,
    y0: Floats,
    sx: Floats,
    sy: Floats,
    bounds: Floats,
    boxes: Floats,
    cylinders: Floats,
    zx: Floats,
    zy: Floats,
    zr: Floats,
) -> tuple[Floats, Ints]:
    """For each segment p0 + t*s, t in [0, 1]: the first t where it leaves the bounds or enters an
    obstacle (inf if never), and the first zombie disc it enters before that (-1 if none).
    """
    n = len(x0)
    wall = np.full(n, np.inf)
    victim = np.full(n, -1, dtype=np.intp)
    x_min, y_min, x_max, y_max = bounds[0], bounds[1], bounds[2], bounds[3]
    for i in range(n):
        px, py, dx, dy = x0[i], y0[i], sx[i], sy[i]
        first = np.inf
        # Leaving the bounds (starting outside: at once).
        for p, d, low, high in ((px, dx, x_min, x_max), (py, dy, y_min, y_max)):
            if p < low or p > high:
                first = 0.0
            elif d > 0:
                first = min(first, (high - p) / d)
            elif d < 0:
                first = min(first, (low - p) / d)
        for b in range(len(boxes)):  # slabs
            enter, leave = 0.0, np.inf
            for p, d, low, high in (
                (px, dx, boxes[b, 0], boxes[b, 2]),
                (py, dy, boxes[b, 1], boxes[b, 3]),
            ):
                if d == 0:
                    if p < low or p > high:
                        enter, leave = np.inf, -np.inf
                else:
                    t0, t1 = (low - p) / d, (high - p) / d
                    enter = max(enter, min(t0, t1))
                    leave = min(leave, max(t0, t1))
            if enter <= leave:
                first = min(first, enter)
        for c in range(len(cylinders)):
            first = min(
                first,
                _enter_disc(px, py, dx, dy, cylinders[c, 0], cylinders[c, 1], cylinders[c, 2]),
            )
        wall[i] = first if first <= 1.0 else np.inf
        limit = min(first, 1.0)
        best = np.inf
        reach = math.sqrt(dx * dx + dy * dy)
        for z in range(len(zx)):
            if abs(zx[z] - px) > reach + zr[z] or abs(zy[z] - py) > reach + zr[z]:
                continue
            t = _enter_disc(px, py, dx, dy, zx[z], zy[z], zr[z])
            if t <= limit and t < best:
                best, victim[i] = t, z
    return wall, victim


@compiled
def _enter_disc(
    px: float, py: float, dx: float, dy: float, cx: float, cy: float, r: float
) -> float:
    """First t >= 0 where p + t*d is inside the disc (0 if it starts inside); inf if never."""
    fx, fy = px - cx, py - cy
    c = fx * fx + fy * fy - r * r
    if c <= 0:
        return 0.0
    a = dx * dx + dy * dy
    b = fx * dx + fy * dy
    disc = b * b - a * c
    if a == 0 or disc < 0 or b >= 0:
        return np.inf
    return (-b - math.sqrt(disc)) / a


@compiled
def first_clear(
    x: Floats,
    y: Floats,
    margin: float,
    boxes: Floats,
    cylinders: Floats,
    rx: Floats,
    ry: Floats,
    distance: float,
) -> int:
    """The first point further than `margin` from every obstacle and at least `distance` from
    every robot; -1 if none is."""
    for i in range(len(x)):
        clear = True
        for b in range(len(boxes)):
            gx = x[i] - min(max(x[i], boxes[b, 0]), boxes[b, 2])
            gy = y[i] - min(max(y[i], boxes[b, 1]), boxes[b, 3])
            clear = clear and gx * gx + gy * gy > margin * margin
        for c in range(len(cylinders)):
            reach = cylinders[c, 2] + margin
            clear = (
                clear and (x[i] - cylinders[c, 0]) ** 2 + (y[i] - cylinders[c, 1]) ** 2 >= reach**2
            )
        for k in range(len(rx)):
            clear = clear and (x[i] - rx[k]) ** 2 + (y[i] - ry[k]) ** 2 >= distance * distance
        if clear:
            return i
    return -1
