"""World frame: floor-marker layouts (both kinds), averaging over frames, the lock, statuses."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from arena.config import CornerMarkers, WorldConfig, load_config
from arena.model.geometry import RigidTransform, rotation_angle_between
from arena.model.types import Pose2D
from arena.sim.overhead.scene import FloorMarker, SceneRenderer, SceneSpec, ScriptedRobot
from arena.vision.camera_model import CameraModel
from arena.vision.detect import Detection
from arena.vision.processor import FrameProcessor
from arena.vision.status import CameraStatus, status_text
from arena.vision.world import WorldEstimator, floor_marker_layout, missing_markers
from tests.config_kit import write_config
from tests.robots_kit import robot_table

CORNERS = WorldConfig(
    frame="corner_markers",
    origin_marker=31,
    origin_marker_size_m=0.08,
    corner_markers=CornerMarkers(bottom_left=31, bottom_right=32, top_left=9, top_right=20),
    corner_marker_size_m=0.08,
    width_m=1.6,
    height_m=0.9,
)
MODEL = CameraModel(
    np.array([[1400.0, 0, 966], [0, 1400, 536], [0, 0, 1]]),
    np.array([-0.06, 0.015, 0.0, 0.0, 0.0]),
    1920,
    1080,
)


def _camera() -> RigidTransform:
    """A camera 2 m above (0.8, 0.1) tilted towards +y."""
    down = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    rot = cv2.Rodrigues(np.array([math.radians(10), 0.0, 0.0]))[0] @ down
    return RigidTransform(rot, -rot @ np.array([0.8, 0.1, 2.0]))


def _observe(
    layout: dict[int, np.ndarray], cam: RigidTransform, noise: float, rng: np.random.Generator
) -> list[Detection]:
    """Project the floor markers and add pixel noise."""
    rvec, tvec = cam.rvec_tvec()
    out = []
    for mid, pts in layout.items():
        px, _ = cv2.projectPoints(pts, rvec, tvec, MODEL.matrix, MODEL.dist)
        out.append(Detection(mid, px.reshape(4, 2) + rng.normal(0, noise, (4, 2))))
    return out


def corner_config(
    tmp_path: Path, size: float, width: float, height: float, robots: list[tuple[str, int]]
) -> Path:
    """arena.toml for a corner-marker world (ids 31, 32, 9, 20) seen by camera "top" from frames."""
    return write_config(
        tmp_path / "arena.toml",
        {
            "markers": {"dictionary": "DICT_4X4_50"},
            "world": {
                "frame": "corner_markers",
                "corner_marker_size_m": size,
                "width_m": width,
                "height_m": height,
                "corner_markers": {
                    "bottom_left": 31,
                    "bottom_right": 32,
                    "top_left": 9,
                    "top_right": 20,
                },
            },
            "cameras": [{"name": "top", "source": "frames", "calibration": "cal.yaml"}],
            "robots": [robot_table(name, marker_id) for name, marker_id in robots],
        },
    )


def test_corner_layout_spans_the_rectangle() -> None:
    """Outer corners: BL's bottom-left (0,0), BR's bottom-right (w,0), TL's top-left (0,h), and so on."""
    layout = floor_marker_layout(CORNERS)
    tl, tr, br, bl = 0, 1, 2, 3  # corner order of a marker
    np.testing.assert_allclose(layout[31][bl], [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(layout[32][br], [1.6, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(layout[9][tl], [0.0, 0.9, 0.0], atol=1e-12)
    np.testing.assert_allclose(layout[20][tr], [1.6, 0.9, 0.0], atol=1e-12)
    np.testing.assert_allclose(layout[31][tr], [0.08, 0.08, 0.0], atol=1e-12)


def test_origin_layout_is_centred_with_printed_axes() -> None:
    """The origin marker's centre is (0,0); its top-right corner is at (+s/2, +s/2)."""
    layout = floor_marker_layout(WorldConfig(origin_marker=10, origin_marker_size_m=0.15))
    assert list(layout) == [10]
    np.testing.assert_allclose(layout[10].mean(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(layout[10][1], [0.075, 0.075, 0.0])


def test_averaging_frames_beats_a_single_frame() -> None:
    """20 noisy frames average to a better extrinsic estimate than one; one bad frame is dropped."""
    cam = _camera()
    rng = np.random.default_rng(5)
    single = WorldEstimator(CORNERS, 1)
    many = WorldEstimator(CORNERS, 20)
    layout = floor_marker_layout(CORNERS)
    single.add(_observe(layout, cam, 0.3, rng))
    for _ in range(19):
        many.add(_observe(layout, cam, 0.3, rng))
    broken = _observe(layout, cam, 0.0, rng)
    broken[0] = Detection(broken[0].marker_id, broken[0].corners + 25.0)  # a hand over a marker
    assert many.add(broken)
    assert many.ready
    one, avg = single.estimate(MODEL), many.estimate(MODEL)
    assert avg.frames_used == 19
    err_one = rotation_angle_between(one.world_to_camera.rotation, cam.rotation)
    err_avg = rotation_angle_between(avg.world_to_camera.rotation, cam.rotation)
    assert err_avg < err_one
    assert np.linalg.norm(avg.camera_position - [0.8, 0.1, 2.0]) < 0.003


def test_frames_missing_a_corner_marker_are_not_used() -> None:
    """All four corner markers must be seen once for a frame to count."""
    est = WorldEstimator(CORNERS, 3)
    obs = _observe(floor_marker_layout(CORNERS), _camera(), 0.0, np.random.default_rng(1))
    assert est.missing(obs[1:]) == [31]
    assert not est.add(obs[1:])
    assert not est.add([*obs, obs[2]])  # marker 9 twice
    assert est.add(obs) and est.collected == 1
    est.reset()
    assert est.collected == 0
    with pytest.raises(ValueError):
        est.estimate(MODEL)


def test_waiting_statuses() -> None:
    """The operator sees what is missing."""
    assert missing_markers(WorldConfig(), [10]) == "origin marker 10"
    assert missing_markers(CORNERS, [20, 9]) == "corner markers 9, 20"
    waiting = status_text(CameraStatus.WAITING_FOR_MARKERS, "origin marker 10")
    assert waiting == "waiting for floor markers: origin marker 10"
    assert status_text(CameraStatus.OK) == "ok"


def test_corner_marker_world_on_rendered_frames(tmp_path: Path) -> None:
    """A rendered corner-marker arena: the processor locks and places robots within 2 mm."""
    floor = tuple(
        FloorMarker(mid, x, y, 0.08)
        for mid, (x, y) in {
            31: (0.04, 0.04),
            32: (1.56, 0.04),
            9: (0.04, 0.86),
            20: (1.56, 0.86),
        }.items()
    )
    robots = (
        ScriptedRobot("a", 4, Pose2D(0.5, 0.3, 0.4)),
        ScriptedRobot("b", 5, Pose2D(1.2, 0.6, -2.8)),
    )
    spec = SceneSpec(
        look_at=(0.8, 0.45), floor_markers=floor, robots=robots, dictionary="DICT_4X4_50"
    )
    renderer = SceneRenderer(spec)
    renderer.model.save(tmp_path / "cal.yaml")
    config = load_config(
        corner_config(tmp_path, 0.08, 1.6, 0.9, [(r.name, r.marker_id) for r in robots])
    )
    proc = FrameProcessor(config, config.cameras[0], lock_frames=3)
    results = [
        proc.process_encoded(renderer.encode(renderer.render(n / 30)), n / 30, n) for n in range(5)
    ]
    assert (results[0].status, results[0].detail) == ("locking world frame", "1/3")
    assert results[-1].status == "ok" and results[-1].origin_locked
    poses = {p.robot: p.pose for p in results[-1].poses}
    for robot in robots:
        assert (
            math.hypot(poses[robot.name].x - robot.start.x, poses[robot.name].y - robot.start.y)
            < 0.002
        )
        assert abs(math.remainder(poses[robot.name].yaw - robot.start.yaw, math.tau)) < 0.005


def test_seed_sized_corner_markers_lock_quickly(tmp_path: Path) -> None:
    """The seeds' 4.6 cm corner markers (889 x 508 mm) seen from 2.6 m are ~25 px, too small
    for the half-size search; the full-resolution fallback still locks in the first frames."""
    size, width, height = 0.046, 0.889, 0.508
    half = size / 2
    floor = tuple(
        FloorMarker(mid, x, y, size)
        for mid, (x, y) in {
            31: (half, half),
            32: (width - half, half),
            9: (half, height - half),
            20: (width - half, height - half),
        }.items()
    )
    robot = ScriptedRobot("pen", 4, Pose2D(0.4, 0.25, 1.0))
    spec = SceneSpec(
        look_at=(width / 2, height / 2),
        floor_markers=floor,
        robots=(robot,),
        dictionary="DICT_4X4_50",
        camera_height_m=2.6,
    )
    renderer = SceneRenderer(spec)
    renderer.model.save(tmp_path / "cal.yaml")
    config = load_config(corner_config(tmp_path, size, width, height, [("pen", 4)]))
    proc = FrameProcessor(config, config.cameras[0], lock_frames=3)
    results = [
        proc.process_encoded(renderer.encode(renderer.render(n / 30)), n / 30, n) for n in range(4)
    ]
    assert results[2].origin_locked
    [pose] = results[3].poses
    assert math.hypot(pose.pose.x - 0.4, pose.pose.y - 0.25) < 0.002
