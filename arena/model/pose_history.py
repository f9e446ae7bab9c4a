"""A short history of one robot's poses, to ask where it was when a video frame was captured.

A camera frame arrives `camera_latency_s` after it was captured; the pose to draw over it is the
tracked pose at the capture time, interpolated between the poses around it (yaw on the circle).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from arena.model.types import Pose2D, wrap_angle


def capture_time(arrival: float, latency_s: float) -> float:
    """When a frame that arrived at `arrival` was captured by a camera `latency_s` behind."""
    if not (math.isfinite(latency_s) and latency_s >= 0.0):
        raise ValueError(f"camera latency must be a finite number >= 0, not {latency_s}")
    return arrival - latency_s


def interpolate(a: Pose2D, b: Pose2D, share: float) -> Pose2D:
    """The pose `share` of the way from a to b (share may be < 0 or > 1: extrapolation)."""
    return Pose2D(
        a.x + share * (b.x - a.x),
        a.y + share * (b.y - a.y),
        wrap_angle(a.yaw + share * wrap_angle(b.yaw - a.yaw)),
    )


@dataclass(frozen=True, slots=True)
class HistoryLimits:
    """How far a history reaches: its length, and how far beyond its ends it answers."""

    span_s: float = 2.0  # samples older than the newest minus this are dropped
    max_samples: int = 256
    before_s: float = 0.05  # a query this much before the oldest sample gets the oldest
    after_s: float = 0.1  # a query this much after the newest is extrapolated
    max_gap_s: float = 0.5  # two samples further apart than this are not interpolated across


class PoseHistory:
    """A short, time-ordered ring of (t, pose) for one robot; `at(t)` interpolates."""

    def __init__(self, limits: HistoryLimits | None = None) -> None:
        """An empty history."""
        self.limits = limits or HistoryLimits()
        self._times: list[float] = []
        self._poses: list[Pose2D] = []

    def __len__(self) -> int:
        """How many samples are held."""
        return len(self._times)

    def add(self, t: float, pose: Pose2D) -> None:
        """Record a pose; late ones are put in their place, one at an existing time replaces it."""
        if not (math.isfinite(t) and math.isfinite(pose.x + pose.y + pose.yaw)):
            raise ValueError(f"pose history needs finite values, got t={t} {pose}")
        i = bisect.bisect_left(self._times, t)
        if i < len(self._times) and self._times[i] == t:
            self._poses[i] = pose
        else:
            self._times.insert(i, t)
            self._poses.insert(i, pose)
        oldest = self._times[-1] - self.limits.span_s
        drop = max(
            bisect.bisect_left(self._times, oldest), len(self._times) - self.limits.max_samples
        )
        if drop > 0:
            del self._times[:drop]
            del self._poses[:drop]

    def at(self, t: float) -> Pose2D | None:
        """The pose at time t, or None when t is outside what the history covers."""
        times, poses, lim = self._times, self._poses, self.limits
        if not times or not math.isfinite(t):
            return None
        if t <= times[0]:
            return poses[0] if times[0] - t <= lim.before_s else None
        if t >= times[-1]:
            if t - times[-1] > lim.after_s:
                return None
            if len(times) < 2 or times[-1] - times[-2] > lim.max_gap_s:
                return poses[-1]
            share = (t - times[-2]) / (times[-1] - times[-2])
            return interpolate(poses[-2], poses[-1], share)
        i = bisect.bisect_right(times, t)
        t0, t1 = times[i - 1], times[i]
        if t1 - t0 > lim.max_gap_s:
            return None
        return interpolate(poses[i - 1], poses[i], (t - t0) / (t1 - t0))

    def newest(self) -> tuple[float, Pose2D] | None:
        """The newest sample, or None when empty."""
        return (self._times[-1], self._poses[-1]) if self._times else None

    def covers(self, t: float) -> bool:
        """Whether t lies between the oldest and the newest sample (interpolation, no guess)."""
        return bool(self._times) and self._times[0] <= t <= self._times[-1]

    def first_from(self, t: float) -> tuple[float, Pose2D] | None:
        """The oldest sample at or after t, or None."""
        i = bisect.bisect_left(self._times, t)
        return (self._times[i], self._poses[i]) if i < len(self._times) else None

    def at_arrival(self, arrival: float, latency_s: float) -> Pose2D | None:
        """The pose when a frame arriving at `arrival` from a camera `latency_s` behind was taken."""
        return self.at(capture_time(arrival, latency_s))


def frame_pose(
    measured: PoseHistory | None, tracked: PoseHistory | None, t: float
) -> Pose2D | None:
    """The pose to draw a video frame captured at t with.

    `measured` holds the track at the overhead frames' capture times (each right after that
    frame's camera pose was applied), `tracked` the published track, each pose carried by
    odometry to the newest input. Between two measured samples: their interpolation. Past the
    newest measured one: on from it towards the first tracked pose at or after t (the odometry's
    guess of where the robot went since that frame). Otherwise the tracked history's answer.
    """
    if measured is not None:
        pose = measured.at(t) if measured.covers(t) else None
        if pose is not None:
            return pose  # None across a gap: the robot was unseen, the odometry knows more
        newest = measured.newest()
        later = None if tracked is None else tracked.first_from(t)
        if newest is not None and later is not None and newest[0] < t:
            (t0, p0), (t1, p1) = newest, later
            if t1 - t0 <= measured.limits.max_gap_s:
                return interpolate(p0, p1, (t - t0) / (t1 - t0))
    return None if tracked is None else tracked.at(t)


class PoseHistories:
    """One PoseHistory per robot, made on a robot's first pose."""

    def __init__(self, limits: HistoryLimits | None = None) -> None:
        """No robot yet."""
        self.limits = limits or HistoryLimits()
        self._robots: dict[str, PoseHistory] = {}

    def add(self, robot: str, t: float, pose: Pose2D) -> None:
        """Record a robot's pose at time t."""
        history = self._robots.get(robot)
        if history is None:
            history = self._robots[robot] = PoseHistory(self.limits)
        history.add(t, pose)

    def at(self, robot: str, t: float) -> Pose2D | None:
        """The robot's pose at time t, or None (unknown robot, or t out of range)."""
        history = self._robots.get(robot)
        return None if history is None else history.at(t)

    def history(self, robot: str) -> PoseHistory | None:
        """The robot's history, or None before its first pose."""
        return self._robots.get(robot)

    def forget(self, robot: str) -> None:
        """Drop a robot's history (it left, or its track was reset)."""
        self._robots.pop(robot, None)
