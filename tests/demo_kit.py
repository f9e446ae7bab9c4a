"""Comparing what the server located with the simulator's truth, for demo tests and benches."""

from __future__ import annotations

import math
from collections.abc import Iterable

from arena.model.types import CameraPose, Pose2D


def located_error(
    pose: CameraPose, truth: Iterable[tuple[float, dict[str, Pose2D]]], window_s: float = 1.0
) -> tuple[float, float] | None:
    """(error in metres, capture time) of a located pose against the frame it came from.

    A live MJPEG frame carries no capture time, so the frame is the one rendered within
    `window_s` before the pose's arrival time whose true pose is nearest (frames are 33 ms and
    about a centimetre apart for a robot at 0.3 m/s, along an arc that does not come back within
    the window; a stationary robot matches any of them).
    """
    best: tuple[float, float] | None = None
    for t, poses in truth:
        true = poses.get(pose.robot)
        if true is None or not pose.t - window_s <= t <= pose.t:
            continue
        error = math.hypot(true.x - pose.pose.x, true.y - pose.pose.y)
        if best is None or error < best[0]:
            best = (error, t)
    return best
