"""The per-robot pose history the video relay stamps frames from."""

from __future__ import annotations

import math

import pytest

from arena.model.pose_history import (
    HistoryLimits,
    PoseHistories,
    PoseHistory,
    capture_time,
    frame_pose,
    interpolate,
)
from arena.model.types import Pose2D


def _history(*samples: tuple[float, float, float, float], **limits: float) -> PoseHistory:
    history = PoseHistory(HistoryLimits(**limits))
    for t, x, y, yaw in samples:
        history.add(t, Pose2D(x, y, yaw))
    return history


def _close(a: Pose2D | None, b: Pose2D) -> None:
    assert a is not None
    assert (a.x, a.y) == (pytest.approx(b.x), pytest.approx(b.y))
    assert math.remainder(a.yaw - b.yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_interpolates_position_and_yaw_between_samples() -> None:
    history = _history((1.0, 0.0, 0.0, 0.0), (1.1, 0.1, -0.2, 0.4))
    _close(history.at(1.025), Pose2D(0.025, -0.05, 0.1))
    _close(history.at(1.1), Pose2D(0.1, -0.2, 0.4))


def test_yaw_is_interpolated_the_short_way_round_the_circle() -> None:
    history = _history((0.0, 0.0, 0.0, math.radians(170)), (0.1, 0.0, 0.0, math.radians(-170)))
    _close(history.at(0.05), Pose2D(0.0, 0.0, math.pi))
    _close(history.at(0.075), Pose2D(0.0, 0.0, math.radians(-175)))


def test_late_samples_go_in_their_place_and_equal_times_replace() -> None:
    history = _history((0.2, 2.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0), (0.1, 1.0, 0.0, 0.0))
    _close(history.at(0.05), Pose2D(0.5, 0.0, 0.0))
    history.add(0.1, Pose2D(3.0, 0.0, 0.0))
    assert len(history) == 3
    _close(history.at(0.1), Pose2D(3.0, 0.0, 0.0))


def test_a_little_past_the_newest_is_extrapolated_further_is_none() -> None:
    history = _history((0.0, 0.0, 0.0, 0.0), (0.1, 0.1, 0.0, 0.2), after_s=0.1)
    _close(history.at(0.15), Pose2D(0.15, 0.0, 0.3))
    assert history.at(0.21) is None


def test_a_little_before_the_oldest_is_clamped_further_is_none() -> None:
    history = _history((1.0, 0.5, 0.5, 1.0), (1.1, 0.6, 0.5, 1.0), before_s=0.05)
    _close(history.at(0.96), Pose2D(0.5, 0.5, 1.0))
    assert history.at(0.9) is None


def test_no_interpolation_across_a_gap_in_tracking() -> None:
    history = _history((0.0, 0.0, 0.0, 0.0), (2.0, 1.0, 0.0, 0.0), max_gap_s=0.5, span_s=5.0)
    assert history.at(1.0) is None
    _close(history.at(2.05), Pose2D(1.0, 0.0, 0.0))  # the newest, not extrapolated from the gap


def test_empty_history_and_non_finite_queries_give_none() -> None:
    assert PoseHistory().at(0.0) is None
    assert _history((0.0, 0.0, 0.0, 0.0)).at(math.nan) is None


def test_the_ring_is_short_by_span_and_by_count() -> None:
    history = _history(*[(i * 0.1, i, 0.0, 0.0) for i in range(40)], span_s=1.0)
    assert len(history) == 11  # 2.9 s back to 3.9 s
    assert history.at(2.8) is None
    counted = _history(*[(i * 0.01, i, 0.0, 0.0) for i in range(40)], max_samples=8)
    assert len(counted) == 8


def test_bad_samples_are_refused() -> None:
    with pytest.raises(ValueError, match="finite"):
        PoseHistory().add(0.0, Pose2D(math.nan, 0.0, 0.0))
    with pytest.raises(ValueError, match="finite"):
        PoseHistory().add(math.inf, Pose2D(0.0, 0.0, 0.0))


def test_capture_time_is_arrival_minus_the_camera_latency() -> None:
    assert capture_time(10.0, 0.12) == pytest.approx(9.88)
    for bad in (-0.1, math.nan, math.inf):
        with pytest.raises(ValueError, match="latency"):
            capture_time(10.0, bad)
    history = _history((9.8, 0.0, 0.0, 0.0), (9.9, 1.0, 0.0, 0.0))
    _close(history.at_arrival(10.0, 0.15), Pose2D(0.5, 0.0, 0.0))


def test_per_robot_histories() -> None:
    histories = PoseHistories()
    histories.add("a", 0.0, Pose2D(0.0, 0.0, 0.0))
    histories.add("a", 0.1, Pose2D(1.0, 0.0, 0.0))
    histories.add("b", 0.0, Pose2D(5.0, 5.0, 0.0))
    _close(histories.at("a", 0.05), Pose2D(0.5, 0.0, 0.0))
    _close(histories.at("b", 0.0), Pose2D(5.0, 5.0, 0.0))
    assert histories.at("c", 0.0) is None
    histories.forget("a")
    assert histories.at("a", 0.05) is None


def test_interpolate_extrapolates_beyond_one() -> None:
    _close(
        interpolate(Pose2D(0, 0, 3.0), Pose2D(1, 0, -3.0), 2.0),
        Pose2D(2, 0, 3.0 + 2 * (2 * math.pi - 6.0)),
    )


# frame_pose: `measured` is the track at overhead capture times, `tracked` the published track
# (each pose carried on by odometry to its newest input, so off while a turn starts or stops).


def test_a_frame_between_two_measured_poses_gets_their_interpolation_not_the_tracked_one() -> None:
    measured = _history((1.0, 0.0, 0.0, 0.0), (1.04, 0.0, 0.0, 0.04))
    tracked = _history((1.01, 0.0, 0.0, 0.03), (1.05, 0.0, 0.0, 0.09))
    _close(frame_pose(measured, tracked, 1.03), Pose2D(0.0, 0.0, 0.03))


def test_a_frame_past_the_newest_measured_pose_goes_on_towards_the_next_tracked_one() -> None:
    measured = _history((1.0, 0.0, 0.0, 0.0), (1.04, 0.1, 0.0, 0.04))
    # The tracked pose published with the measured one at 1.04, carried by odometry to 1.10,
    # and an older one that must not count (it is before the frame).
    tracked = _history((1.02, 5.0, 5.0, 1.0), (1.10, 0.16, 0.0, 0.16))
    _close(frame_pose(measured, tracked, 1.06), Pose2D(0.12, 0.0, 0.08))
    # Beyond every tracked pose as well: the tracked history extrapolates (at most `after_s`).
    _close(frame_pose(measured, tracked, 1.12), tracked.at(1.12))


def test_a_gap_in_the_measured_poses_or_none_at_all_leaves_the_frame_to_the_tracked_ones() -> None:
    measured = _history((1.0, 0.0, 0.0, 0.0), (2.0, 1.0, 0.0, 0.0), max_gap_s=0.5)
    tracked = _history((1.4, 0.3, 0.0, 0.0), (1.6, 0.5, 0.0, 0.0))
    _close(frame_pose(measured, tracked, 1.5), Pose2D(0.4, 0.0, 0.0))  # unseen: odometry
    _close(frame_pose(None, tracked, 1.5), Pose2D(0.4, 0.0, 0.0))
    _close(frame_pose(measured, None, 1.0), Pose2D(0.0, 0.0, 0.0))
    assert frame_pose(measured, None, 1.5) is None
    assert frame_pose(None, None, 1.5) is None
    # Too long past the newest measured pose to go on from it.
    late = _history((3.0, 9.0, 0.0, 0.0))
    assert frame_pose(measured, late, 2.9) is None


def test_newest_covers_and_first_from() -> None:
    history = _history((1.0, 0.0, 0.0, 0.0), (2.0, 1.0, 0.0, 0.0))
    assert history.newest() == (2.0, Pose2D(1.0, 0.0, 0.0))
    assert history.covers(1.0) and history.covers(2.0) and not history.covers(2.01)
    assert history.first_from(1.5) == (2.0, Pose2D(1.0, 0.0, 0.0))
    assert history.first_from(1.0) == (1.0, Pose2D(0.0, 0.0, 0.0))
    assert history.first_from(2.5) is None
    empty = PoseHistory()
    assert empty.newest() is None and not empty.covers(0.0) and empty.first_from(0.0) is None
