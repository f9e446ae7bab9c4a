"""The synthetic scene generator: exact trajectories, geometrically exact frames, files on disk."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from arena.config import load_config
from arena.model.geometry import marker_object_points
from arena.model.types import Pose2D
from arena.sim.overhead.scenario import benchmark_spec, write_scene
from arena.sim.overhead.scene import DriveSegment, SceneRenderer, ScriptedRobot
from arena.vision.camera_model import CameraModel
from arena.vision.detect import MarkerDetector

MOVER = ScriptedRobot(
    "m",
    11,
    Pose2D(0.1, -0.2, 0.3),
    (DriveSegment(0.5, 0.3, 0.0), DriveSegment(0.7, 0.2, 1.5), DriveSegment(0.4, 0.0, -3.0)),
)


@pytest.fixture(scope="module")
def renderer() -> SceneRenderer:
    """The benchmark scene (3 standing robots, 7 patrolling), rendered once per module."""
    return SceneRenderer(benchmark_spec())


def test_arc_integration_matches_fine_euler_steps() -> None:
    """The closed-form pose equals a fine numerical integration of the drive schedule."""
    dt = 1e-5
    x, y, yaw = 0.1, -0.2, 0.3
    for k in range(int(1.55 / dt)):
        seg = MOVER._segment(k * dt + dt / 2)[0]
        x += seg.v * math.cos(yaw) * dt
        y += seg.v * math.sin(yaw) * dt
        yaw += seg.w * dt
    pose = MOVER.pose(1.55)
    assert pose.x == pytest.approx(x, abs=1e-4)
    assert pose.y == pytest.approx(y, abs=1e-4)
    assert math.remainder(pose.yaw - yaw, 2 * math.pi) == pytest.approx(0, abs=1e-4)


def test_wheel_speeds_follow_the_seed_kinematics() -> None:
    """`v = r/2 (wR + wL)` and `w = r/L (wR - wL)` give back each segment's speeds."""
    r, axle = MOVER.wheel_radius_m, MOVER.wheel_distance_m
    for t, (v, w) in ((0.2, (0.3, 0.0)), (0.9, (0.2, 1.5)), (1.4, (0.0, -3.0))):
        left, right = MOVER.wheel_speeds(t)
        assert r / 2 * (right + left) == pytest.approx(v)
        assert r / axle * (right - left) == pytest.approx(w)


def test_rendered_marker_corners_match_the_exact_projection(renderer: SceneRenderer) -> None:
    """Detected corners of the floor and standing-robot markers sit on their projections."""
    spec = renderer.spec
    image = cv2.imdecode(
        np.frombuffer(renderer.encode(renderer.render(0.5)), np.uint8), cv2.IMREAD_GRAYSCALE
    )
    detector = MarkerDetector(spec.dictionary)
    found = {d.marker_id: d for d in detector.refine(image, detector.search(image))}
    rvec, tvec = renderer.extrinsics.rvec_tvec()
    checked = 0
    for robot in spec.robots[:3]:  # standing
        pose = robot.pose(0.5)
        c, s = math.cos(pose.yaw - math.pi / 2), math.sin(pose.yaw - math.pi / 2)
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        world = marker_object_points(robot.marker_size_m) @ rot.T + [
            pose.x,
            pose.y,
            robot.marker_height_m,
        ]
        truth, _ = cv2.projectPoints(world, rvec, tvec, renderer.model.matrix, renderer.model.dist)
        err = np.abs(found[robot.marker_id].corners - truth.reshape(4, 2)).max()
        assert err < 0.3, f"{robot.name}: corner error {err:.3f} px"
        checked += 1
    origin = spec.floor_markers[0]
    truth, _ = cv2.projectPoints(
        marker_object_points(origin.size_m), rvec, tvec, renderer.model.matrix, renderer.model.dist
    )
    assert np.abs(found[origin.marker_id].corners - truth.reshape(4, 2)).max() < 0.2
    assert checked == 3


def test_frames_carry_noise_and_motion_blur(renderer: SceneRenderer) -> None:
    """Two renders of the same instant differ by the sensor noise; moving markers are smeared."""
    a = renderer.render(0.3)[:, :, 0].astype(np.float32)
    b = renderer.render(0.3)[:, :, 0].astype(np.float32)
    diff_std = float(np.std(a - b))
    # noise sigma 5 per frame, scaled by the light field (gain ~0.6..1.1), then quantized
    assert 5.0 < diff_std < 9.0
    moving, standing = renderer.spec.robots[5], renderer.spec.robots[0]
    assert renderer._blur_steps(moving, 0.3) > 8
    assert renderer._blur_steps(standing, 0.3) == 1


def test_visibility_flag(renderer: SceneRenderer) -> None:
    """A robot outside the field of view is flagged invisible."""
    robot = renderer.spec.robots[0]
    assert renderer.visible(robot, robot.pose(0.0))
    assert not renderer.visible(robot, Pose2D(3.0, 0.0, 0.0))


def test_write_scene_files(tmp_path: Path, renderer: SceneRenderer) -> None:
    """Frames, truth (CSV and JSON), odometry, calibration and an arena.toml that loads."""
    out = write_scene(tmp_path, renderer.spec, frames=3, renderer=renderer)
    assert sorted(p.name for p in out.frames.iterdir()) == [
        "000000.jpg",
        "000001.jpg",
        "000002.jpg",
    ]
    rows = list(csv.DictReader(out.truth_csv.open()))
    assert len(rows) == 3 * len(renderer.spec.robots)
    assert {"frame", "t", "robot", "marker_id", "x", "y", "yaw", "visible"} <= set(rows[0])
    truth = json.loads(out.truth_json.read_text())
    assert truth["frames"] == 3 and len(truth["extrinsics"]["rvec"]) == 3
    with out.odometry_csv.open() as fh:
        header = fh.readline().strip()
    assert header == "t,robot,omega_left,omega_right"
    model = CameraModel.load(out.calibration)
    np.testing.assert_allclose(model.matrix, renderer.model.matrix)
    config = load_config(out.config)
    assert [r.marker_id for r in config.robots] == [r.marker_id for r in renderer.spec.robots]
    assert config.cameras[0].calibration is not None
