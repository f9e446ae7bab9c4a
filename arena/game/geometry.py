"""Vectorised geometry against the obstacles and bounds: containment, push-out, segment casts."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from arena.game.settings import Bounds, Obstacle, Shape

Floats = npt.NDArray[np.float64]
Bools = npt.NDArray[np.bool_]

_TINY = 1e-300  # 1 / _TINY and (a few metres) / _TINY stay finite


@dataclass(frozen=True, eq=False)
class Blockers:
    """The obstacles as arrays: boxes (x0, y0, x1, y1) and cylinders (cx, cy, r)."""

    boxes: Floats  # (B, 4)
    cylinders: Floats  # (C, 3)

    @classmethod
    def of(cls, obstacles: tuple[Obstacle, ...]) -> Blockers:
        """Pack obstacles into arrays."""
        boxes = [
            (o.x - o.size_x / 2, o.y - o.size_y / 2, o.x + o.size_x / 2, o.y + o.size_y / 2)
            for o in obstacles
            if o.shape is Shape.BOX
        ]
        cylinders = [(o.x, o.y, o.size_x / 2) for o in obstacles if o.shape is Shape.CYLINDER]
        return cls(
            np.array(boxes, dtype=np.float64).reshape(-1, 4),
            np.array(cylinders, dtype=np.float64).reshape(-1, 3),
        )

    def inside(self, x: Floats, y: Floats, margin: float = 0.0) -> Bools:
        """Whether each point lies within `margin` of an obstacle."""
        hit = np.zeros(len(x), dtype=bool)
        if len(self.boxes):
            b = self.boxes
            px, py = x[:, None], y[:, None]
            dx = px - np.minimum(np.maximum(px, b[:, 0]), b[:, 2])
            dy = py - np.minimum(np.maximum(py, b[:, 1]), b[:, 3])
            hit |= (dx * dx + dy * dy <= margin * margin).any(axis=1)  # the box itself too
        if len(self.cylinders):
            c = self.cylinders
            dx, dy, reach = x[:, None] - c[:, 0], y[:, None] - c[:, 1], c[:, 2] + margin
            hit |= (dx * dx + dy * dy < reach * reach).any(axis=1)
        return hit

    def push_out(self, x: Floats, y: Floats, radius: Floats) -> None:
        """Move discs of `radius` centred at (x, y) out of every obstacle, in place.

        Each pass resolves, per disc, its deepest overlap; a second pass settles corners where
        a disc touched two obstacles.
        """
        moved = self._push_once(x, y, radius)
        if len(moved):  # only the discs that moved can need a second push
            mx, my = x[moved], y[moved]
            self._push_once(mx, my, radius[moved])
            x[moved], y[moved] = mx, my

    def _push_once(self, x: Floats, y: Floats, radius: Floats) -> npt.NDArray[np.intp]:
        """One pass over the boxes, then the cylinders; the indices of the discs moved."""
        moved = [np.zeros(0, dtype=np.intp)]
        if len(self.boxes):
            moved.append(_out_of_boxes(self.boxes, x, y, radius))
        if len(self.cylinders):
            moved.append(_out_of_cylinders(self.cylinders, x, y, radius))
        return np.unique(np.concatenate(moved)) if len(moved) > 2 else moved[-1]

    def cast(self, x0: Floats, y0: Floats, dx: Floats, dy: Floats) -> Floats:
        """First t in [0, 1] at which each segment p0 + t*d enters an obstacle; inf if never."""
        first = np.full(len(x0), np.inf)
        if len(self.boxes):
            b = self.boxes
            # Liang-Barsky; a zero component becomes a tiny one (its slab is then all or nothing).
            ix = 1.0 / np.where(dx == 0, _TINY, dx)[:, None]
            iy = 1.0 / np.where(dy == 0, _TINY, dy)[:, None]
            tx0, tx1 = (b[:, 0] - x0[:, None]) * ix, (b[:, 2] - x0[:, None]) * ix
            ty0, ty1 = (b[:, 1] - y0[:, None]) * iy, (b[:, 3] - y0[:, None]) * iy
            enter = np.maximum(np.maximum(np.minimum(tx0, tx1), np.minimum(ty0, ty1)), 0.0)
            leave = np.minimum(np.maximum(tx0, tx1), np.maximum(ty0, ty1))
            hit = (enter <= leave) & (enter <= 1.0)
            first = np.minimum(first, np.where(hit, enter, np.inf).min(axis=1))
        if len(self.cylinders):
            c = self.cylinders
            x, y, sx, sy = x0[:, None], y0[:, None], dx[:, None], dy[:, None]
            first = np.minimum(
                first, circle_cast(x, y, sx, sy, c[:, 0], c[:, 1], c[:, 2]).min(axis=1)
            )
        return first


def _out_of_boxes(boxes: Floats, x: Floats, y: Floats, radius: Floats) -> npt.NDArray[np.intp]:
    """Push discs out of the boxes they overlap, in place; the indices of those moved."""
    x0, y0, x1, y1 = boxes[:, 0], boxes[:, 1], boxes[:, 2], boxes[:, 3]
    px, py = x[:, None], y[:, None]
    dx = px - np.minimum(np.maximum(px, x0), x1)
    dy = py - np.minimum(np.maximum(py, y0), y1)
    d2 = dx * dx + dy * dy
    i, b = np.nonzero(d2 < (radius * radius)[:, None])
    if not len(i):
        return i
    dxp, dyp, d, r = dx[i, b], dy[i, b], np.sqrt(d2[i, b]), radius[i]
    inside = d == 0
    scale = np.where(inside, 0.0, (r - d) / np.where(inside, 1.0, d))
    nx, ny = x[i] + dxp * scale, y[i] + dyp * scale
    if inside.any():  # the centre is in the box: leave by the nearest face
        k, bk, rk = np.flatnonzero(inside), b[inside], r[inside]
        qx, qy = x[i[k]], y[i[k]]
        exits = np.stack([qx - x0[bk], x1[bk] - qx, qy - y0[bk], y1[bk] - qy])
        face = exits.argmin(axis=0)
        nx[k] = np.where(face == 0, x0[bk] - rk, np.where(face == 1, x1[bk] + rk, qx))
        ny[k] = np.where(face == 2, y0[bk] - rk, np.where(face == 3, y1[bk] + rk, qy))
    x[i], y[i] = nx, ny  # a disc in two boxes leaves one now, the other on the next pass
    return i


def _out_of_cylinders(
    cylinders: Floats, x: Floats, y: Floats, radius: Floats
) -> npt.NDArray[np.intp]:
    """Push discs out of the cylinders they overlap, in place; the indices of those moved."""
    dx = x[:, None] - cylinders[:, 0]
    dy = y[:, None] - cylinders[:, 1]
    reach = cylinders[:, 2] + radius[:, None]
    i, c = np.nonzero(dx * dx + dy * dy < reach * reach)
    if not len(i):
        return i
    dxp, dyp = dx[i, c], dy[i, c]
    d = np.sqrt(dxp * dxp + dyp * dyp)
    centre = d < 1e-9  # exactly at the centre: leave along +x
    ux = np.where(centre, 1.0, dxp / np.where(centre, 1.0, d))
    uy = np.where(centre, 0.0, dyp / np.where(centre, 1.0, d))
    x[i] = cylinders[c, 0] + ux * reach[i, c]
    y[i] = cylinders[c, 1] + uy * reach[i, c]
    return i


def circle_cast(
    x0: Floats, y0: Floats, dx: Floats, dy: Floats, cx: Floats, cy: Floats, r: Floats
) -> Floats:
    """First t in [0, 1] where segment p0 + t*d enters the circle (c, r), else inf; broadcasts.

    A segment starting inside a circle hits it at t = 0.
    """
    fx = x0 - cx
    fy = y0 - cy
    a = dx * dx + dy * dy
    b = fx * dx + fy * dy
    c = fx * fx + fy * fy - r * r
    disc = b * b - a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (-b - np.sqrt(np.maximum(disc, 0.0))) / a
    inside = c <= 0
    ok = inside | ((disc >= 0) & (t >= 0) & (t <= 1) & (a > 0))
    result: Floats = np.where(ok, np.where(inside, 0.0, t), np.inf)
    return result


def bounds_cast(bounds: Bounds, x0: Floats, y0: Floats, dx: Floats, dy: Floats) -> Floats:
    """First t in [0, 1] at which each segment leaves the bounds; else inf."""
    # Starting outside gives t <= 0 (stops at once); a zero component never reaches its bound.
    gap_x = np.where(dx > 0, bounds.x_max - x0, np.where(dx < 0, bounds.x_min - x0, 1.0))
    gap_y = np.where(dy > 0, bounds.y_max - y0, np.where(dy < 0, bounds.y_min - y0, 1.0))
    tx = gap_x / np.where(dx == 0, _TINY, dx)
    ty = gap_y / np.where(dy == 0, _TINY, dy)
    t = np.maximum(np.minimum(tx, ty), 0.0)
    result: Floats = np.where(t <= 1.0, t, np.inf)
    return result


def clamp_to_bounds(bounds: Bounds, x: Floats, y: Floats, radius: Floats) -> None:
    """Keep discs inside the bounds, in place."""
    np.clip(x, bounds.x_min + radius, bounds.x_max - radius, out=x)
    np.clip(y, bounds.y_min + radius, bounds.y_max - radius, out=y)
