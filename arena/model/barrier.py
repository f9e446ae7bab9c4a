"""Barrier certificates for unicycles sharing a floor (after Robotarium's
`create_unicycle_barrier_certificate`): the smallest change to every robot's (v, omega) that keeps
each pair at least a safety distance apart. Pure: a small QP solved by Hildreth's method."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from arena.model.types import Pose2D

Certificate = Callable[
    [Sequence[Pose2D], Sequence[tuple[float, float]], Sequence[float] | None],
    list[tuple[float, float]],
]


def make_unicycle_barrier(
    safety_distance_m: float,
    projection_m: float = 0.04,
    gain: float = 4.0,
    iterations: int = 60,
) -> Certificate:
    """A certificate for robot centres at least `safety_distance_m` apart.

    Each unicycle is treated as a single integrator at the point `projection_m` ahead of it (a
    near-identity map that the unicycle can steer in any direction); those points are kept
    `safety_distance_m + 2 * projection_m` apart, so the centres keep the safety distance. With
    h = |pi - pj|^2 - D^2 the constraint is dh/dt >= -gain * h: robots may approach, ever slower.
    """
    if safety_distance_m <= 0 or projection_m <= 0 or gain <= 0:
        raise ValueError("safety distance, projection and gain must be positive")
    keep = safety_distance_m + 2.0 * projection_m

    def certificate(
        poses: Sequence[Pose2D],
        commands: Sequence[tuple[float, float]],
        weights: Sequence[float] | None = None,
    ) -> list[tuple[float, float]]:
        """The safe (v, omega) per robot, as close as possible to the wanted `commands`; a robot
        with a larger weight (one drawing) gives way less than the others."""
        if len(poses) != len(commands):
            raise ValueError("one command per pose")
        weight = list(weights) if weights is not None else [1.0] * len(poses)
        if len(weight) != len(poses) or min(weight, default=1.0) <= 0:
            raise ValueError("one positive weight per pose")
        points = [_ahead(p, projection_m) for p in poses]
        wanted = [
            _to_point_velocity(p, c, projection_m) for p, c in zip(poses, commands, strict=True)
        ]
        rows: list[tuple[int, int, float, float, float]] = []  # i, j, dx, dy, bound
        for i in range(len(points)):
            for j in range(i + 1, len(points)):
                dx, dy = points[i][0] - points[j][0], points[i][1] - points[j][1]
                h = dx * dx + dy * dy - keep * keep
                # -2 d . (ui - uj) <= gain * h
                rows.append((i, j, dx, dy, gain * h))
        safe = _hildreth(wanted, rows, weight, iterations)
        return [_to_unicycle(p, u, projection_m) for p, u in zip(poses, safe, strict=True)]

    return certificate


def _ahead(pose: Pose2D, distance: float) -> tuple[float, float]:
    return pose.x + distance * math.cos(pose.yaw), pose.y + distance * math.sin(pose.yaw)


def _to_point_velocity(
    pose: Pose2D, command: tuple[float, float], distance: float
) -> tuple[float, float]:
    """Velocity of the point ahead for a unicycle command (v, omega)."""
    v, omega = command
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return v * c - distance * omega * s, v * s + distance * omega * c


def _to_unicycle(pose: Pose2D, u: tuple[float, float], distance: float) -> tuple[float, float]:
    """The unicycle command (v, omega) that moves the point ahead at velocity u."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return c * u[0] + s * u[1], (-s * u[0] + c * u[1]) / distance


def _hildreth(
    wanted: list[tuple[float, float]],
    rows: list[tuple[int, int, float, float, float]],
    weight: list[float],
    iterations: int,
) -> list[tuple[float, float]]:
    """Solve min sum w_i |ui - wanted_i|^2 s.t. -2 d_ij . (ui - uj) <= b_ij by dual coordinate
    ascent (Hildreth): exact for this QP as the iterations grow, and feasible for one pair."""
    u = [list(w) for w in wanted]
    duals = [0.0] * len(rows)
    for _ in range(iterations):
        moved = 0.0
        for k, (i, j, dx, dy, bound) in enumerate(rows):
            # a . u with a = (-2d for robot i, +2d for robot j); |a|^2_W = 4 |d|^2 (1/wi + 1/wj)
            wi, wj = 1.0 / weight[i], 1.0 / weight[j]
            norm = 4.0 * (dx * dx + dy * dy) * (wi + wj)
            if norm < 1e-12:
                continue
            value = -2.0 * (dx * (u[i][0] - u[j][0]) + dy * (u[i][1] - u[j][1]))
            step = max(-duals[k], (value - bound) / norm)
            if step == 0.0:
                continue
            duals[k] += step
            u[i][0] += 2.0 * dx * step * wi
            u[i][1] += 2.0 * dy * step * wi
            u[j][0] -= 2.0 * dx * step * wj
            u[j][1] -= 2.0 * dy * step * wj
            moved = max(moved, abs(step))
        if moved < 1e-9:
            break
    return [(p[0], p[1]) for p in u]
