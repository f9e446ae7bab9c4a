"""Comparing what the server located with the simulator's truth, for demo tests and benches."""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

from arena.model.types import CameraPose, Pose2D

# The overhead camera stamps its frames to the microsecond (X-Timestamp): a pose's frame is the
# rendered one whose capture time is this close to the pose's.
SAME_FRAME_S = 2e-6


def truth_at(
    truth: Sequence[tuple[float, dict[str, Pose2D]]], t: float, robot: str
) -> Pose2D | None:
    """The true pose of `robot` in the rendered frame captured at t (truth in time order)."""
    i = bisect.bisect_left(truth, t - SAME_FRAME_S, key=lambda entry: entry[0])
    if i < len(truth) and abs(truth[i][0] - t) <= SAME_FRAME_S:
        return truth[i][1].get(robot)
    return None


def truth_between(
    truth: Sequence[tuple[float, dict[str, Pose2D]]], t: float, robot: str, gap_s: float = 0.25
) -> tuple[float, float] | None:
    """The true (x, y) of `robot` at any time t, interpolated between the rendered frames around
    it (at most `gap_s` apart: 0.25 s of a 0.15 m arc at 0.14 m/s bows 0.7 mm from its chord, a
    frame's 33 ms a few micrometres); None outside."""
    i = bisect.bisect_left(truth, t, key=lambda entry: entry[0])
    if i == len(truth) or (i == 0 and truth[0][0] != t):
        return None
    t1, after = truth[i]
    t0, before = truth[max(i - 1, 0)]
    a, b = before.get(robot), after.get(robot)
    if a is None or b is None or t1 - t0 > gap_s:
        return None
    w = 0.0 if t1 == t0 else (t - t0) / (t1 - t0)
    return a.x + w * (b.x - a.x), a.y + w * (b.y - a.y)


def located_error(
    pose: CameraPose, truth: Sequence[tuple[float, dict[str, Pose2D]]]
) -> tuple[float, float] | None:
    """(error in metres, capture time) of a located pose against the frame it came from, found
    by the capture time the frame carried through to the pose; None if no such frame is known."""
    true = truth_at(truth, pose.t, pose.robot)
    if true is None:
        return None
    return math.hypot(true.x - pose.pose.x, true.y - pose.pose.y), pose.t
