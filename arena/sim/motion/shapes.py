"""The paths the control benchmark and its tests drive: straight, U-curve, acute zigzag, circle."""

from __future__ import annotations

import math

from arena.model.paths import Point
from arena.model.types import Pose2D


def arc(cx: float, cy: float, r: float, start: float, sweep: float, step_m: float) -> list[Point]:
    """Points on a circular arc from angle `start` through `sweep` (rad), about `step_m` apart."""
    n = max(2, math.ceil(abs(sweep) * r / step_m))
    return [
        (cx + r * math.cos(start + sweep * k / n), cy + r * math.sin(start + sweep * k / n))
        for k in range(n + 1)
    ]


def straight() -> list[Point]:
    """A 1 m straight line."""
    return [(0.3, 0.5), (1.3, 0.5)]


def u_curve(radius: float = 0.2) -> list[Point]:
    """0.5 m straight, a half circle, 0.5 m straight back."""
    bend = arc(0.8, 0.5 + radius, radius, -math.pi / 2, math.pi, 0.01)
    return [(0.3, 0.5), *bend, (0.3, 0.5 + 2 * radius)]


def zigzag(angle_deg: float = 30.0, leg_m: float = 0.4, legs: int = 4) -> list[Point]:
    """A polyline whose consecutive legs meet at `angle_deg` (acute corners)."""
    turn = math.pi - math.radians(angle_deg)
    heading = math.radians(angle_deg) / 2
    points = [(0.4, 0.4)]
    for k in range(legs):
        x, y = points[-1]
        points.append((x + leg_m * math.cos(heading), y + leg_m * math.sin(heading)))
        heading += turn if k % 2 == 0 else -turn
    return points


def circle(radius: float = 0.3) -> list[Point]:
    """A full circle, counter-clockwise, starting at its bottom."""
    return arc(0.8, 0.5 + radius, radius, -math.pi / 2, 2 * math.pi, 0.01)


PATHS = {"straight": straight, "u_curve": u_curve, "zigzag_30deg": zigzag, "circle": circle}


def start_pose(points: list[Point]) -> Pose2D:
    """At the first point, facing along the first segment."""
    (x0, y0), (x1, y1) = points[0], points[1]
    return Pose2D(x0, y0, math.atan2(y1 - y0, x1 - x0))


def picture() -> list[list[Point]]:
    """A house with a door, a roof, the sun, a hill and the ground: strokes for two robots."""
    walls = [(0.4, 0.35), (0.8, 0.35), (0.8, 0.7), (0.4, 0.7), (0.4, 0.35)]
    roof = [(0.38, 0.7), (0.6, 0.9), (0.82, 0.7)]
    door = [(0.55, 0.35), (0.55, 0.52), (0.65, 0.52), (0.65, 0.35)]
    sun = arc(1.1, 0.8, 0.1, 0.0, 2 * math.pi, 0.01)
    hill = [(0.9 + 0.35 * k / 35, 0.5 + 0.05 * math.sin(math.pi * k / 35)) for k in range(36)]
    ground = [(0.9, 0.35), (1.25, 0.35)]
    return [walls, roof, door, sun, hill, ground]
