"""Several cameras, one robot: the weights, the fused pose and the tracker's handover."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from pathlib import Path

import pytest

from arena.config import ArenaConfig, parse_config
from arena.model.ekf import EkfParams, RobotEkf, Verdict
from arena.model.fusion import Measurement, advance, edge_taper, expected_error, fuse
from arena.model.types import CameraPose, Pose2D, PoseSource, RobotPose
from arena.tracking import Tracker

MARKER_M = 0.11
PX_PER_M = 700.0  # a 1080p camera 2 m up sees a 0.11 m marker about 77 px wide
SIDE_PX = MARKER_M * PX_PER_M


def _config() -> ArenaConfig:
    robot = {
        "name": "a",
        "marker_id": 4,
        "marker_size_m": MARKER_M,
        "marker_height_m": 0.1,
        "wheel_radius_m": 0.0275,
        "wheel_distance_m": 0.114,
    }
    return parse_config({"robots": [robot]}, Path("arena.toml"))


def test_fusing_weighs_each_measurement_by_its_inverse_variance() -> None:
    a = Measurement(Pose2D(0.0, 0.0, 0.0), 0.001, 0.01)
    b = Measurement(Pose2D(0.003, -0.003, 0.03), 0.002, 0.02)  # twice the error: a quarter weight
    fused = fuse([a, b])
    assert fused.pose.x == pytest.approx(0.003 * 0.2)
    assert fused.pose.y == pytest.approx(-0.003 * 0.2)
    assert fused.pose.yaw == pytest.approx(
        math.atan2(0.2 * math.sin(0.03), 0.8 + 0.2 * math.cos(0.03))
    )
    assert fused.sigma_xy == pytest.approx(1 / math.sqrt(1 / 0.001**2 + 1 / 0.002**2))
    assert fuse([a]) is a
    with pytest.raises(ValueError):
        fuse([])


def test_yaw_is_averaged_on_the_circle() -> None:
    left = Measurement(Pose2D(0, 0, math.radians(179)), 0.001, 0.01)
    right = Measurement(Pose2D(0, 0, math.radians(-179)), 0.001, 0.01)
    assert abs(fuse([left, right]).pose.yaw) == pytest.approx(math.pi)


def test_the_expected_error_grows_for_small_markers_and_towards_the_image_edge() -> None:
    well_inside = expected_error(MARKER_M, SIDE_PX, 500.0)
    smaller = expected_error(MARKER_M, SIDE_PX / 2, 500.0)
    near_edge = expected_error(MARKER_M, SIDE_PX, SIDE_PX / 4)
    assert smaller[0] == pytest.approx(2 * well_inside[0])
    assert smaller[1] == pytest.approx(2 * well_inside[1])
    assert near_edge[0] > 1.5 * well_inside[0]
    # Continuous and monotonic: the weight falls smoothly to a floor at the border.
    tapers = [edge_taper(d, SIDE_PX) for d in range(0, 200, 2)]
    assert all(b >= a for a, b in itertools.pairwise(tapers))
    assert tapers[0] == pytest.approx(0.01)
    assert tapers[-1] == 1.0
    assert max(b - a for a, b in itertools.pairwise(tapers)) < 0.05


def test_advance_follows_the_unicycle_arc() -> None:
    moved = advance(Pose2D(0, 0, 0), 0.2, 0.0, 0.5)
    assert (moved.x, moved.y, moved.yaw) == pytest.approx((0.1, 0.0, 0.0))
    turned = advance(Pose2D(1, 1, 0.5), 0.0, 1.0, 0.25)
    assert (turned.x, turned.y, turned.yaw) == pytest.approx((1, 1, 0.75))


def test_the_ekf_weighs_a_measurement_by_its_own_expected_error() -> None:
    params = EkfParams(camera_sigma_xy=0.001)
    sure, unsure = (RobotEkf(params, 0.0275, 0.114) for _ in range(2))
    for ekf, sigma in ((sure, 0.0), (unsure, 0.01)):
        ekf.add_camera(0.0, Pose2D(0, 0, 0))
        ekf.add_camera(0.001, Pose2D(0.002, 0, 0), sigma_xy=sigma)
    assert sure.estimate().pose.x > 5 * unsure.estimate().pose.x > 0
    assert sure.add_camera(0.002, Pose2D(0, 0, 0), sigma_xy=-1.0) is Verdict.IGNORED
    assert sure.add_camera(0.002, Pose2D(0, 0, 0), sigma_yaw=math.nan) is Verdict.IGNORED


class _Camera:
    """A camera seeing the floor up to an edge along x, its extrinsics off by `bias_x`."""

    def __init__(self, name: str, edge_x: float, sees_below: bool, bias_x: float) -> None:
        self.name, self.edge_x, self.sees_below, self.bias_x = name, edge_x, sees_below, bias_x

    def measure(self, truth: Pose2D, t: float, frame: int) -> CameraPose | None:
        inside_m = (self.edge_x - truth.x) if self.sees_below else (truth.x - self.edge_x)
        border_px = inside_m * PX_PER_M - SIDE_PX / 2
        if border_px < 2.0:
            return None  # the marker left the image
        sigma_xy, sigma_yaw = expected_error(MARKER_M, SIDE_PX, border_px)
        pose = Pose2D(truth.x + self.bias_x, truth.y, truth.yaw)
        return CameraPose("a", 4, pose, t, frame, self.name, sigma_xy, sigma_yaw)


def _cross(cameras: list[_Camera], speed: float = 0.2, fps: float = 30.0) -> list[RobotPose]:
    """A robot driving +x at `speed` from x = -0.6 to 0.6 under the cameras, camera-only."""
    poses: list[RobotPose] = []
    tracker = Tracker(_config(), poses.append)
    frames = round(1.2 / speed * fps)
    for i in range(frames + 1):
        t = i / fps
        truth = Pose2D(-0.6 + speed * t, 0.3, 0.0)
        for camera in cameras:
            measured = camera.measure(truth, t, i)
            if measured is not None:
                tracker.add_camera_pose(measured)
    return poses


def test_a_robot_crossing_the_overlap_is_handed_over_without_a_jump() -> None:
    # Camera `left` sees x < 0.25, `right` x > -0.25; their extrinsics disagree by 2 mm.
    left = _Camera("left", 0.25, True, +0.001)
    right = _Camera("right", -0.25, False, -0.001)
    poses = _cross([left, right])
    newest: dict[float, RobotPose] = {}
    for pose in poses:
        newest[pose.t] = pose  # the frame's last publication holds both cameras
    track = [newest[t] for t in sorted(newest)]
    assert {p.source for p in track} == {PoseSource.CAMERA}
    steps = [b.pose.x - a.pose.x for a, b in itertools.pairwise(track)]
    expected = 0.2 / 30
    # The 2 mm disagreement is spread over the overlap: no frame moves more than 0.15 mm off.
    assert max(abs(s - expected) for s in steps) < 0.15e-3
    # Out of the overlap each camera's own pose, in the middle of it the mean of both.
    assert track[0].pose.x == pytest.approx(-0.6 + 0.001, abs=1e-9)
    assert track[-1].pose.x == pytest.approx(0.6 - 0.001, abs=1e-9)
    middle = min(track, key=lambda p: abs(p.t - 3.0))
    assert middle.pose.x == pytest.approx(0.0, abs=1e-5)


def test_without_the_edge_weights_the_handover_would_jump() -> None:
    # The same crossing, every measurement weighed alike: the 1 mm step the taper removes.
    class Flat(_Camera):
        def measure(self, truth: Pose2D, t: float, frame: int) -> CameraPose | None:
            measured = super().measure(truth, t, frame)
            return None if measured is None else replace(measured, sigma_xy=1e-4, sigma_yaw=1e-3)

    poses = _cross([Flat("left", 0.25, True, +0.001), Flat("right", -0.25, False, -0.001)])
    newest = {p.t: p for p in poses}
    track = [newest[t] for t in sorted(newest)]
    steps = [b.pose.x - a.pose.x for a, b in itertools.pairwise(track)]
    assert max(abs(s - 0.2 / 30) for s in steps) > 0.9e-3


def test_a_camera_that_stops_leaves_the_other_tracking_alone() -> None:
    poses: list[RobotPose] = []
    tracker = Tracker(_config(), poses.append)
    truth = Pose2D(0.0, 0.0, 0.0)
    sigma = expected_error(MARKER_M, SIDE_PX, 500.0)
    for i in range(30):
        t = i / 30
        tracker.add_camera_pose(CameraPose("a", 4, Pose2D(0.001, 0, 0), t, i, "left", *sigma))
        if i < 10:  # `right` is lost after a third of a second
            tracker.add_camera_pose(CameraPose("a", 4, Pose2D(-0.001, 0, 0), t, i, "right", *sigma))
    assert poses[10 * 2 - 1].pose.x == pytest.approx(0.0, abs=1e-9)  # both, equally weighted
    late = [p for p in poses if p.t > 10 / 30 + 0.05]
    assert late and all(p.pose.x == pytest.approx(truth.x + 0.001) for p in late)
    assert tracker.pose_at("a", 29 / 30) is not None


def test_unsynchronised_cameras_are_fused_at_the_newest_capture_time_in_any_arrival_order() -> None:
    poses: list[RobotPose] = []
    tracker = Tracker(_config(), poses.append)
    sigma = expected_error(MARKER_M, SIDE_PX, 500.0)

    def truth(t: float) -> Pose2D:
        return Pose2D(0.2 * t, 0.1, 0.0)  # driving +x at 0.2 m/s

    for i in range(30):
        t = i / 30
        tracker.add_camera_pose(CameraPose("a", 4, truth(t), t, i, "left", *sigma))
        if i:  # `right` captures half a frame earlier, and its frame arrives after left's
            late = t - 1 / 60
            tracker.add_camera_pose(CameraPose("a", 4, truth(late), late, i, "right", *sigma))
            newest = poses[-1]
            assert newest.t == pytest.approx(t)
            if i < 5:
                continue  # the track's speed is still settling
            assert newest.pose.x == pytest.approx(truth(t).x, abs=5e-5)
    assert len({p.robot for p in poses}) == 1
