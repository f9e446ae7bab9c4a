"""Path following for a unicycle: pure pursuit with a speed-scheduled lookahead, stopping and turning
in place at sharp corners, latency compensation and wheel limits. Pure: no I/O, no clocks.

A controller is made by a factory (`make_pure_pursuit`) and called as
`controller(pose, state) -> (v, omega)`; `advance(state, pose)` moves the progress along the path.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from enum import StrEnum

from arena.model.kinematics import move, wheel_speeds
from arena.model.paths import SHARP_TURN_RAD, Point, Polyline, split_legs
from arena.model.types import Pose2D, wrap_angle

INTEGRAL_LIMIT = 0.0005  # m^2: the most the integral may correct (a few per cent wheel mismatch)


PROGRESS_WINDOW_M = 0.25  # how far along the path one update may move the progress


class LegPhase(StrEnum):
    """What the follower is doing on its current leg."""

    DRIVE = "drive"
    TURN = "turn"  # turning in place at a sharp corner (or at the start)
    DONE = "done"


@dataclass(frozen=True)
class PathState:
    """Progress along a path cut into legs: which leg, how far along it (m), and the phase."""

    legs: tuple[Polyline, ...]
    leg: int = 0
    s: float = 0.0
    phase: LegPhase = LegPhase.TURN
    speed_cap: float | None = None  # m/s, e.g. to keep a time-stamped path on schedule
    integral: float = 0.0  # signed cross-track error integrated over the arc length (m^2)

    @property
    def current(self) -> Polyline:
        """The leg being followed."""
        return self.legs[self.leg]

    @property
    def done(self) -> bool:
        """Whether the end of the last leg has been reached."""
        return self.phase is LegPhase.DONE

    @property
    def travelled(self) -> float:
        """Arc length done so far over all legs (m)."""
        return sum(leg.length for leg in self.legs[: self.leg]) + self.s


Controller = Callable[[Pose2D, PathState], tuple[float, float]]


def start_path(points: Sequence[Point], sharp_rad: float = SHARP_TURN_RAD) -> PathState:
    """A fresh state at the start of the path: first turn to face it, then drive."""
    return PathState(tuple(split_legs(points, sharp_rad)))


@dataclass(frozen=True)
class Limits:
    """Speeds and accelerations the follower keeps to (SI units)."""

    speed: float = 0.15  # cruise speed, m/s
    min_speed: float = 0.01  # creeping speed near a stop, m/s
    accel: float = 0.4  # m/s^2, for slowing into a stop
    turn_rate: float = 3.0  # rad/s, turning in place
    aligned_rad: float = math.radians(1.5)  # a turn in place ends within this heading error
    arrive_m: float = 0.002  # a leg ends this close to its end (along the path)
    settle_s: float = 0.15  # time constant of the final creep into a leg's end


def advance(state: PathState, pose: Pose2D, limits: Limits | None = None) -> PathState:
    """The state after the robot reached `pose`: progress projected forward, leg and phase moved.

    Progress only moves forward and within a short window, so a path that passes near itself
    (a U-turn, a closed circle) is never cut short.
    """
    lim = limits or Limits()
    if state.phase is LegPhase.DONE:
        return state
    leg = state.current
    if state.phase is LegPhase.TURN:
        error = wrap_angle(leg.heading_at(state.s) - pose.yaw)
        if abs(error) <= lim.aligned_rad:
            return replace(state, phase=LegPhase.DRIVE)
        return state
    s = leg.project(pose.x, pose.y, state.s, state.s + PROGRESS_WINDOW_M)
    if leg.length - s <= lim.arrive_m:
        if state.leg + 1 >= len(state.legs):
            return replace(state, s=leg.length, phase=LegPhase.DONE)
        return replace(state, leg=state.leg + 1, s=0.0, phase=LegPhase.TURN, integral=0.0)
    if s <= state.s:
        return state
    px, py = leg.point_at(s)
    heading = leg.heading_at(s)
    offset = math.cos(heading) * (pose.y - py) - math.sin(heading) * (pose.x - px)  # left: +
    integral = state.integral + offset * (s - state.s)
    integral = max(-INTEGRAL_LIMIT, min(INTEGRAL_LIMIT, integral))
    return replace(state, s=s, integral=integral)


def make_pure_pursuit(
    limits: Limits | None = None,
    lookahead_min_m: float = 0.025,
    lookahead_gain_s: float = 0.2,
    align_rad: float = math.radians(35.0),
    integral_gain: float = 2000.0,
) -> Controller:
    """Pure pursuit: aim at the path point one lookahead away (lookahead = min + gain * speed),
    steer on the arc through it; slow as the heading error grows and to stop at each leg's end;
    turn in place when the aim point is more than `align_rad` off the heading. The cross-track
    error integrated over the distance driven cancels a steady curvature bias (unequal wheels)."""
    lim = limits or Limits()

    def controller(pose: Pose2D, state: PathState) -> tuple[float, float]:
        """(v, omega) for a robot at `pose` (already predicted to when the command applies)."""
        if state.phase is LegPhase.DONE:
            return 0.0, 0.0
        leg = state.current
        if state.phase is LegPhase.TURN:
            return 0.0, _turn_rate(wrap_angle(leg.heading_at(state.s) - pose.yaw), lim)
        to_end = max(0.0, leg.length - state.s)
        # Slow into each leg's end: constant deceleration, then a linear creep over the last
        # centimetres, so the latency prediction does not declare the vertex reached early.
        v = min(lim.speed, math.sqrt(2.0 * lim.accel * to_end), to_end / lim.settle_s)
        if state.speed_cap is not None:
            v = min(v, max(0.0, state.speed_cap))
        v = max(v, lim.min_speed if state.speed_cap is None else 0.0)
        distance = lookahead_min_m + lookahead_gain_s * v
        (gx, gy), _ = leg.lookahead(pose.x, pose.y, state.s, distance)
        dx, dy = gx - pose.x, gy - pose.y
        alpha = wrap_angle(math.atan2(dy, dx) - pose.yaw)
        if abs(alpha) > align_rad:
            return 0.0, _turn_rate(alpha, lim)
        v *= max(0.2, math.cos(alpha)) ** 2
        aim = math.hypot(dx, dy)
        curvature = 2.0 * math.sin(alpha) / max(aim, 1e-6) - integral_gain * state.integral
        return v, v * curvature

    return controller


def _turn_rate(error: float, lim: Limits) -> float:
    """A turn-in-place rate proportional to the heading error, bounded, never stalling."""
    rate = min(lim.turn_rate, max(0.4, 4.0 * abs(error)))
    return math.copysign(rate, error)


def limit_wheels(
    v: float, omega: float, wheel_radius: float, wheel_distance: float, max_wheel: float
) -> tuple[float, float]:
    """Wheel speeds (rad/s) for (v, omega), scaled down together if either exceeds `max_wheel`:
    the curvature v/omega is kept, only the pace drops."""
    left, right = wheel_speeds(v, omega, wheel_radius, wheel_distance)
    top = max(abs(left), abs(right))
    if top > max_wheel > 0.0:
        scale = max_wheel / top
        left, right = left * scale, right * scale
    return left, right


@dataclass(frozen=True)
class Command:
    """A (v, omega) command and the time it takes effect on the robot (s, any one clock)."""

    t: float
    v: float
    omega: float


def predict(pose: Pose2D, pose_t: float, commands: Sequence[Command], until: float) -> Pose2D:
    """The pose at `until` from one measured at `pose_t`, driven by the commands in effect between
    (each holds until the next one's time). Compensates the pose and command latency."""
    v, omega = 0.0, 0.0
    for command in commands:
        if command.t <= pose_t:
            v, omega = command.v, command.omega
    t = pose_t
    for command in commands:
        if command.t <= pose_t:
            continue
        if command.t >= until:
            break
        pose = move(pose, v, omega, command.t - t)
        t, v, omega = command.t, command.v, command.omega
    return move(pose, v, omega, max(0.0, until - t))
