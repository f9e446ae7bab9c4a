"""The seed drawing robot's steering, kept as the baseline: compare the distances from the goal
point to the marker's corners and turn fast or slow to the nearer side, else go straight."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from arena.model.paths import Point
from arena.model.types import Pose2D


@dataclass(frozen=True)
class WaypointState:
    """The seed's progress: the waypoints and the index of the one being driven to."""

    points: tuple[Point, ...]
    index: int = 0

    @property
    def done(self) -> bool:
        """Whether every waypoint has been reached."""
        return self.index >= len(self.points)


SeedController = Callable[[Pose2D, WaypointState], tuple[float, float]]


def marker_corners(pose: Pose2D, half: float) -> tuple[Point, Point, Point, Point]:
    """Front-left, front-right, rear-left, rear-right corners of a marker of half size `half`."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)

    def corner(forward: float, left: float) -> Point:
        """World position of a point given in the robot frame."""
        return pose.x + forward * c - left * s, pose.y + forward * s + left * c

    return corner(half, half), corner(half, -half), corner(-half, half), corner(-half, -half)


def advance_waypoint(state: WaypointState, pose: Pose2D, reach_m: float = 0.02) -> WaypointState:
    """Move to the next waypoint once the robot is within `reach_m` of the current one."""
    index = state.index
    while index < len(state.points):
        gx, gy = state.points[index]
        if math.hypot(gx - pose.x, gy - pose.y) > reach_m:
            break
        index += 1
    return replace(state, index=index) if index != state.index else state


def make_seed_steering(
    speed: float = 0.15,
    wheel_distance: float = 0.114,
    marker_half_m: float = 0.055,
    slow_band_m: float = 0.004,
    fast_band_m: float = 0.02,
) -> SeedController:
    """The seed's rules: goal behind or far off to a side -> fast turn (inner wheel stopped);
    a little off -> slow turn (inner wheel at half speed); else straight ahead."""

    def controller(pose: Pose2D, state: WaypointState) -> tuple[float, float]:
        """(v, omega) toward the current waypoint."""
        if state.done:
            return 0.0, 0.0
        goal = state.points[state.index]
        front_left, front_right, rear_left, rear_right = (
            math.dist(goal, corner) for corner in marker_corners(pose, marker_half_m)
        )
        side = 1.0 if front_left < front_right else -1.0  # +1: the goal is to the left
        difference = abs(front_left - front_right)
        behind = min(rear_left, rear_right) < min(front_left, front_right)
        if behind or difference > fast_band_m:
            inner = 0.0
        elif difference > slow_band_m:
            inner = 0.5
        else:
            return speed, 0.0
        # outer wheel at `speed`, inner at `inner * speed`.
        v = speed * (1.0 + inner) / 2.0
        omega = side * speed * (1.0 - inner) / wheel_distance
        return v, omega

    return controller


def resample(points: Sequence[Point], spacing_m: float) -> tuple[Point, ...]:
    """Points every `spacing_m` along the polyline (the ends kept), as a touch screen samples a
    stroke."""
    out: list[Point] = [points[0]]
    carry = 0.0
    for (x0, y0), (x1, y1) in itertools.pairwise(points):
        length = math.hypot(x1 - x0, y1 - y0)
        t = spacing_m - carry
        while t < length:
            out.append((x0 + (x1 - x0) * t / length, y0 + (y1 - y0) * t / length))
            t += spacing_m
        carry = length - (t - spacing_m)
    if out[-1] != points[-1]:
        out.append(points[-1])
    return tuple(out)
