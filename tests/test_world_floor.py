"""The `camera` world frame: the floor fitted to robot markers, the frame it defines, footprint."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from arena.model.geometry import RigidTransform, marker_object_points
from arena.sim.overhead.scene import SceneSpec
from arena.vision.floor import (
    Floor,
    FloorError,
    MarkerSample,
    fit_floor,
    footprint,
    reprojection_px,
)

SPEC = SceneSpec(tilt_deg=18.0, roll_deg=2.5, camera_height_m=2.0, look_at=(0.3, -0.2))
MODEL = SPEC.camera_model()
SIM = SPEC.world_to_camera()


def _sample(x: float, y: float, yaw: float, size: float, height: float, noise: float, rng):
    """A marker lying flat at (x, y, height) of the simulated world, as the camera sees it."""
    c, s = math.cos(yaw), math.sin(yaw)
    turn = np.array([[s, c, 0.0], [-c, s, 0.0], [0.0, 0.0, 1.0]])
    world = marker_object_points(size) @ turn.T + [x, y, height]
    pixels, _ = cv2.projectPoints(
        SIM.apply(world), np.zeros(3), np.zeros(3), MODEL.matrix, MODEL.dist
    )
    return MarkerSample(pixels.reshape(4, 2) + rng.normal(0, noise, (4, 2)), size, height)


def _robots(count: int, noise: float, seed: int = 3) -> list[MarkerSample]:
    rng = np.random.default_rng(seed)
    return [
        _sample(
            float(rng.uniform(-0.7, 1.2)),
            float(rng.uniform(-0.7, 0.4)),
            float(rng.uniform(-math.pi, math.pi)),
            0.11,
            float(rng.choice([0.08, 0.10, 0.12])),
            noise,
            rng,
        )
        for _ in range(count)
    ]


def _frame_error(estimate: RigidTransform) -> tuple[float, float]:
    """(origin error m, largest axis angle error deg) against the frame's definition."""
    truth = Floor.of_world(SIM).world_to_camera()
    origin = float(np.linalg.norm(estimate.translation - truth.translation))
    cosines = np.clip(np.sum(estimate.rotation * truth.rotation, axis=0), -1, 1)
    return origin, float(np.degrees(np.arccos(cosines)).max())


def test_the_frame_follows_its_definition() -> None:
    """Origin on the optical axis on the floor; +x the image rows on the floor; z up."""
    frame = Floor.of_world(SIM).world_to_camera()
    origin_camera = frame.translation
    assert origin_camera[0] == pytest.approx(0) and origin_camera[1] == pytest.approx(0)
    floor_world = SIM.inverse().apply(origin_camera[None])[0]
    assert floor_world[2] == pytest.approx(0, abs=1e-9)  # on the floor
    x_axis, y_axis, z_axis = frame.rotation.T  # the world axes in camera coordinates
    assert x_axis[1] == pytest.approx(0, abs=1e-12)  # no part along the image's columns
    assert x_axis[0] > 0.9  # left to right
    assert y_axis[1] < 0  # the image's bottom-to-top is camera -y
    camera_centre = frame.inverse().translation
    assert camera_centre[2] > 1.9  # z up: the camera is above the floor
    assert np.cross(x_axis, y_axis) == pytest.approx(z_axis)


@pytest.mark.parametrize(("count", "noise"), [(1, 0.0), (6, 0.0), (30, 0.15)])
def test_the_floor_fit_recovers_the_frame(count: int, noise: float) -> None:
    """Robot markers at their own heights give the frame: exact without noise; with 0.15 px of
    corner noise over 30 markers the origin within 5 mm and the axes within 0.2°."""
    floor, rms = fit_floor(_robots(count, noise), MODEL)
    origin, angle = _frame_error(floor.world_to_camera())
    if noise == 0.0:
        assert origin < 1e-4 and angle < 0.01 and rms < 1e-5
    else:
        assert origin < 0.005 and angle < 0.2


def test_positions_in_the_frame_keep_the_true_geometry() -> None:
    """Distances between located markers match the truth within a millimetre."""
    samples = _robots(20, 0.1)
    floor, _ = fit_floor(samples, MODEL)
    frame = floor.world_to_camera()
    assert reprojection_px(samples, frame, MODEL) < 0.3
    truth = Floor.of_world(SIM).world_to_camera()
    from arena.model.geometry import intersect_rays_with_plane, undistort_to_normalized

    def centres(transform: RigidTransform) -> np.ndarray:
        return np.array(
            [
                intersect_rays_with_plane(
                    undistort_to_normalized(s.corners, MODEL.matrix, MODEL.dist),
                    transform,
                    s.height_m,
                ).mean(axis=0)[:2]
                for s in samples
            ]
        )

    got, want = centres(frame), centres(truth)
    i, j = np.triu_indices(len(samples), 1)
    gap = np.linalg.norm(got[i] - got[j], axis=1) - np.linalg.norm(want[i] - want[j], axis=1)
    assert np.abs(gap).max() < 0.002


def test_footprint_is_seen_whole() -> None:
    """Every corner of the footprint rectangle projects inside the image."""
    frame = Floor.of_world(SIM).world_to_camera()
    rect = footprint(frame, MODEL)
    assert rect is not None
    x_min, y_min, x_max, y_max = rect
    assert x_min < 0 < x_max and y_min < 0 < y_max  # the origin is in view
    corners = np.array([[x_min, y_min, 0], [x_max, y_min, 0], [x_max, y_max, 0], [x_min, y_max, 0]])
    pixels, _ = cv2.projectPoints(
        frame.apply(corners), np.zeros(3), np.zeros(3), MODEL.matrix, MODEL.dist
    )
    pixels = pixels.reshape(-1, 2)
    assert (pixels >= -0.5).all() and (pixels[:, 0] <= SPEC.width).all()
    assert (pixels[:, 1] <= SPEC.height).all()
    assert (x_max - x_min) > 2.0 and (y_max - y_min) > 1.0  # 2 m up, 1400 px focal: ~2.7x1.5 m


def test_a_floor_the_camera_does_not_look_at_is_refused() -> None:
    """The optical axis parallel to the floor; no marker at all."""
    with pytest.raises(FloorError, match="optical axis"):
        Floor(np.array([0.0, -1.0, 0.0]), 1.0).world_to_camera()
    with pytest.raises(FloorError, match="no robot marker"):
        fit_floor([], MODEL)


def _to_camera_frame(spec: SceneSpec) -> RigidTransform:
    """Simulated world -> the `camera` frame the scene's camera defines."""
    sim = spec.world_to_camera()
    return Floor.of_world(sim).world_to_camera().inverse().compose(sim)


def test_rendered_robots_lock_the_camera_frame(tmp_path) -> None:
    """A tilted camera, no floor marker, seed 001's .npy calibration pair: the frame locks from
    the robots' markers and poses come out in it, within 25 mm and 1°."""
    from arena.config import load_config
    from arena.sim.overhead.scenario import arena_toml, benchmark_robots
    from arena.sim.overhead.scene import SceneRenderer
    from arena.vision.processor import FrameProcessor

    robots = benchmark_robots(6, standing=6)  # ids 11..16, inside DICT_3X3_32's 32
    spec = SceneSpec(tilt_deg=15.0, floor_markers=(), robots=robots, dictionary="DICT_3X3_32")
    np.save(tmp_path / "calibration_matrix.npy", spec.camera_model().matrix)
    np.save(tmp_path / "distortion_coefficients.npy", spec.camera_model().dist.reshape(1, -1))
    config_path = tmp_path / "arena.toml"
    config_path.write_text(arena_toml(spec, "calibration_matrix.npy", "frames", frame="camera"))
    config = load_config(config_path)
    processor = FrameProcessor(config, config.cameras[0], lock_frames=3)
    renderer = SceneRenderer(spec)
    results = [
        processor.process_encoded(renderer.encode(renderer.render(n / 30)), n / 30, n)
        for n in range(6)
    ]
    assert results[0].status == "locking world frame"
    assert processor.world is not None and processor.world.footprint_m is not None
    to_frame = _to_camera_frame(spec)
    poses = {p.robot: p.pose for p in results[-1].poses}
    assert len(poses) == 6
    for robot in spec.robots:
        truth = robot.pose(5 / 30)
        x, y, _ = to_frame.apply(np.array([[truth.x, truth.y, 0.0]]))[0]
        heading = to_frame.rotation @ [math.cos(truth.yaw), math.sin(truth.yaw), 0.0]
        got = poses[robot.name]
        assert math.hypot(got.x - x, got.y - y) < 0.025, robot.name
        error = math.remainder(got.yaw - math.atan2(heading[1], heading[0]), math.tau)
        assert abs(error) < math.radians(1.0), robot.name
    # Refresh: the floor is estimated again from the next frames.
    first = processor.world
    processor.refresh_world()
    again = [
        processor.process_encoded(renderer.encode(renderer.render(n / 30)), n / 30, n)
        for n in range(6, 9)
    ]
    assert [r.status for r in again] == ["locking world frame", "locking world frame", "ok"]
    assert processor.world is not None and processor.world is not first
