"""The track manager: pose sources, staleness, unknown robots and a broken subscriber."""

from __future__ import annotations

from pathlib import Path

import pytest

from arena.config import ArenaConfig, parse_config
from arena.model.kinematics import move, wheel_speeds
from arena.model.types import CameraPose, OdometrySample, Pose2D, PoseSource, RobotPose
from arena.tracking import Tracker

R, L = 0.0275, 0.114


def _config(stale_after_s: float = 1.0) -> ArenaConfig:
    robot = {
        "marker_size_m": 0.11,
        "marker_height_m": 0.1,
        "wheel_radius_m": R,
        "wheel_distance_m": L,
    }
    data = {
        "robots": [{"name": "a", "marker_id": 4, **robot}, {"name": "b", "marker_id": 5, **robot}],
        "tracking": {"stale_after_s": stale_after_s},
    }
    return parse_config(data, Path("arena.toml"))


def _camera(robot: str, t: float, pose: Pose2D) -> CameraPose:
    return CameraPose(robot, 4, pose, t, round(t * 30), "top")


def test_camera_only_robot_is_camera_and_odometry_makes_it_fused() -> None:
    poses: list[RobotPose] = []
    tracker = Tracker(_config(), poses.append)
    tracker.add_camera_pose(_camera("a", 0.0, Pose2D(0.1, 0.2, 0.3)))
    assert [p.source for p in poses] == [PoseSource.CAMERA]
    assert poses[0].marker_id == 4
    tracker.add_odometry(OdometrySample("a", 0.01, 1.0, 1.0))
    tracker.add_camera_pose(_camera("a", 1 / 30, Pose2D(0.1, 0.2, 0.3)))
    assert poses[-1].source is PoseSource.FUSED
    assert tracker.pose_at("a", 1 / 30).source is PoseSource.FUSED
    assert tracker.pose_at("b", 1 / 30) is None


def test_hidden_marker_with_odometry_publishes_odometry_poses_that_follow_the_robot() -> None:
    poses: list[RobotPose] = []
    tracker = Tracker(_config(), poses.append)
    wl, wr = wheel_speeds(0.2, 0.0, R, L)
    tracker.add_camera_pose(_camera("a", 0.0, Pose2D(0.0, 0.0, 0.0)))
    for i in range(1, 11):  # seen for 1/3 s, driving +x at 0.2 m/s
        tracker.add_odometry(OdometrySample("a", i / 30 - 0.01, wl, wr))
        tracker.add_camera_pose(_camera("a", i / 30, move(Pose2D(0, 0, 0), 0.2, 0, i / 30)))
    poses.clear()
    for i in range(1, 21):  # then hidden for one second
        tracker.add_odometry(OdometrySample("a", 1 / 3 + i / 20, wl, wr))
    assert len(poses) >= 18
    assert {p.source for p in poses} == {PoseSource.ODOMETRY}
    assert poses[-1].pose.x == pytest.approx(0.2 * (1 / 3 + 1), abs=3e-3)
    assert tracker.pose_at("a", poses[-1].t).source is PoseSource.ODOMETRY


def test_silent_track_goes_stale_once_and_restarts_on_new_input() -> None:
    poses: list[RobotPose] = []
    tracker = Tracker(_config(stale_after_s=0.5), poses.append)
    tracker.add_camera_pose(_camera("a", 0.0, Pose2D(1.0, 1.0, 0.0)))
    tracker.tick(0.4)
    assert not any(p.stale for p in poses)
    tracker.tick(0.6)
    tracker.tick(0.7)
    stale = [p for p in poses if p.stale]
    assert len(stale) == 1
    assert stale[0].pose == Pose2D(1.0, 1.0, 0.0)
    assert tracker.pose_at("a", 0.7) is None
    # A pose far away is not gated against the forgotten belief: the track starts over there.
    tracker.add_camera_pose(_camera("a", 5.0, Pose2D(-1.0, 0.5, 2.0)))
    assert poses[-1].pose == Pose2D(-1.0, 0.5, 2.0)
    assert not poses[-1].stale


def test_unknown_robots_are_counted_and_a_failing_callback_does_not_break_tracking() -> None:
    calls: list[RobotPose] = []

    def broken(pose: RobotPose) -> None:
        calls.append(pose)
        raise RuntimeError("subscriber bug")

    tracker = Tracker(_config(), broken)
    tracker.add_camera_pose(_camera("ghost", 0.0, Pose2D(0, 0, 0)))
    tracker.add_odometry(OdometrySample("ghost", 0.0, 1.0, 1.0))
    assert tracker.stats.unknown_robot == 2
    tracker.add_camera_pose(_camera("a", 0.0, Pose2D(0, 0, 0)))
    tracker.add_camera_pose(_camera("a", 0.033, Pose2D(0, 0, 0)))
    assert len(calls) == 2
    assert tracker.robots() == ("a", "b")


def test_a_pose_carries_the_capture_time_of_the_newest_frame_in_it() -> None:
    poses: list[RobotPose] = []
    tracker = Tracker(_config(), poses.append)
    wl, wr = wheel_speeds(0.2, 0.0, R, L)
    tracker.add_camera_pose(_camera("a", 1.0, Pose2D(0.0, 0.0, 0.0)))
    assert (poses[-1].t, poses[-1].seen_t) == (1.0, 1.0)
    tracker.add_odometry(OdometrySample("a", 1.05, wl, wr))  # arrived before the next frame
    tracker.add_camera_pose(_camera("a", 1.03, Pose2D(0.006, 0.0, 0.0)))  # captured before it
    assert poses[-1].source is PoseSource.FUSED
    assert (poses[-1].t, poses[-1].seen_t) == (1.05, 1.03)  # the estimate's time, the frame's
    for i in range(1, 8):  # hidden: odometry carries the last frame's estimate on
        tracker.add_odometry(OdometrySample("a", 1.05 + i / 20, wl, wr))
    assert poses[-1].source is PoseSource.ODOMETRY and poses[-1].seen_t == 1.03
    odometry_only = Tracker(_config(), poses.append)
    odometry_only.add_odometry(OdometrySample("b", 1.0, wl, wr))
    assert odometry_only.pose_at("b", 1.0) is None  # nothing to carry on without a frame


def test_a_robot_in_view_of_a_slow_camera_is_fused_not_odometry_only() -> None:
    # The camera's poses arrive 80 ms after their capture; odometry at 50 Hz is current.
    poses: list[RobotPose] = []
    tracker = Tracker(_config(), poses.append)
    wl, wr = wheel_speeds(0.2, 0.0, R, L)
    start = Pose2D(0.0, 0.0, 0.0)
    for step in range(1, 51):  # one second
        now = step / 50
        tracker.add_odometry(OdometrySample("a", now, wl, wr))
        if step % 2 == 0 and now >= 0.08:  # a frame every 40 ms, heard 80 ms late
            captured = now - 0.08
            tracker.add_camera_pose(_camera("a", captured, move(start, 0.2, 0, captured)))
    assert poses and {p.source for p in poses[1:]} == {PoseSource.FUSED}
    poses.clear()
    for step in range(51, 71):  # then the marker is hidden: odometry only, after 0.1 s
        tracker.add_odometry(OdometrySample("a", step / 50, wl, wr))
    assert {p.source for p in poses} == {PoseSource.ODOMETRY}
    assert 1.1 <= round(poses[0].t, 6) <= 1.12  # about UNSEEN_AFTER_S after the last frame


def test_a_frame_pose_is_the_track_at_the_camera_capture_time_not_carried_on_by_odometry() -> None:
    poses: list[RobotPose] = []
    frame_poses: list[RobotPose] = []
    tracker = Tracker(_config(), poses.append, on_frame_pose=frame_poses.append)
    tracker.add_camera_pose(_camera("a", 0.0, Pose2D(0.1, 0.2, 0.3)))
    # The wheels turn the robot on the spot at 1 rad/s from 0.02 on; the camera's next frame,
    # of 0.05, is located once odometry has reached 0.12.
    turning = wheel_speeds(0.0, 1.0, R, L)
    for t in (0.02, 0.07, 0.12):
        tracker.add_odometry(OdometrySample("a", t, *turning))
    tracker.add_camera_pose(_camera("a", 0.05, Pose2D(0.1, 0.2, 0.33)))
    assert [p.t for p in frame_poses] == [0.0, 0.05]
    assert frame_poses[-1].seen_t == 0.05 and frame_poses[-1].source is PoseSource.FUSED
    assert frame_poses[-1].pose.yaw == pytest.approx(0.33, abs=0.005)
    assert poses[-1].t == 0.12 and poses[-1].pose.yaw > 0.37  # on with the wheels since
    assert tracker.stats.camera_poses == 2
