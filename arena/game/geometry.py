"""The obstacles as arrays, and the tests against them: containment, clearance, push-out."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from arena.game import kernels
from arena.game.settings import Obstacle, Shape

Floats = npt.NDArray[np.float64]
Bools = npt.NDArray[np.bool_]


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

    def first_clear(
        self, x: Floats, y: Floats, margin: float, robots: Floats, distance: float
    ) -> int | None:
        """The first of these points clear of the obstacles by `margin` and at least `distance`
        from every robot (rows of x, y); None if none is."""
        rx, ry = np.ascontiguousarray(robots[:, 0]), np.ascontiguousarray(robots[:, 1])
        found = kernels.first_clear(x, y, margin, self.boxes, self.cylinders, rx, ry, distance)
        return None if found < 0 else int(found)

    def push_out(self, x: Floats, y: Floats, radius: Floats) -> None:
        """Move discs of `radius` centred at (x, y) out of every obstacle, in place."""
        kernels.push_out(x, y, radius, self.boxes, self.cylinders)
