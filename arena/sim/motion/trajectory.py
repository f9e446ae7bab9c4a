"""Simulated robots: a start pose and a cyclic schedule of (v, w) segments, integrated exactly."""

from __future__ import annotations

import math
from dataclasses import dataclass

from arena.model.kinematics import move, wheel_speeds
from arena.model.types import Pose2D


@dataclass(frozen=True)
class DriveSegment:
    """Constant forward speed v (m/s) and turn rate w (rad/s) for `duration` seconds."""

    duration: float
    v: float
    w: float


@dataclass(frozen=True)
class ScriptedRobot:
    """A robot of the scene: marker, geometry, start pose and a cyclic drive schedule."""

    name: str
    marker_id: int
    start: Pose2D
    schedule: tuple[DriveSegment, ...] = ()
    marker_size_m: float = 0.11
    marker_height_m: float = 0.10
    body_m: float = 0.15
    wheel_radius_m: float = 0.0275
    wheel_distance_m: float = 0.114

    def wheel_speeds(self, t: float) -> tuple[float, float]:
        """(omega_left, omega_right) in rad/s at time t (seed kinematics inverted)."""
        seg = self._segment(t)[0]
        return wheel_speeds(seg.v, seg.w, self.wheel_radius_m, self.wheel_distance_m)

    def pose(self, t: float) -> Pose2D:
        """The exact pose at time t (piecewise-constant (v, w) integrated along arcs)."""
        if not self.schedule:
            return self.start
        seg, t0, pose = self._segment(t)
        return move(pose, seg.v, seg.w, t - t0)

    def _segment(self, t: float) -> tuple[DriveSegment, float, Pose2D]:
        """The segment active at t, its start time and the pose at its start."""
        if not self.schedule:
            return DriveSegment(math.inf, 0.0, 0.0), 0.0, self.start
        period = sum(s.duration for s in self.schedule)
        pose, t0 = self.start, 0.0
        while True:
            for seg in self.schedule:
                if t < t0 + seg.duration:
                    return seg, t0, pose
                pose = move(pose, seg.v, seg.w, seg.duration)
                t0 += seg.duration
            if period <= 0:
                return self.schedule[-1], t0, pose
