"""Robot poses from corners: ray–plane at the marker height, PnP only when that cannot fit."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from arena.config import RobotConfig
from arena.model.geometry import RigidTransform, marker_object_points
from arena.vision.camera_model import CameraModel
from arena.vision.detect import Detection
from arena.vision.locate import LocateMethod, locate_robots, pnp_pose

MODEL = CameraModel(
    np.array([[1400.0, 0, 966], [0, 1401, 536], [0, 0, 1]]),
    np.array([-0.06, 0.015, 0.0004, -0.0003, 0.0]),
    1920,
    1080,
)
ROBOT = RobotConfig(
    name="ide1202",
    marker_id=4,
    marker_size_m=0.11,
    marker_height_m=0.10,
    wheel_radius_m=0.0275,
    wheel_distance_m=0.114,
    agent_id=1,
)


def _camera() -> RigidTransform:
    """2 m above (0, -0.35), tilted 10° towards +y."""
    down = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    rot = cv2.Rodrigues(np.array([math.radians(10), 0.0, 0.0]))[0] @ down
    return RigidTransform(rot, -rot @ np.array([0.0, -0.35, 2.0]))


def _pixels(x: float, y: float, yaw: float, z: float, cam: RigidTransform) -> np.ndarray:
    """Image corners of a robot marker (+y = forward = yaw) centred at (x, y, z)."""
    c, s = math.cos(yaw - math.pi / 2), math.sin(yaw - math.pi / 2)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    world = marker_object_points(0.11) @ rot.T + [x, y, z]
    rvec, tvec = cam.rvec_tvec()
    px, _ = cv2.projectPoints(world, rvec, tvec, MODEL.matrix, MODEL.dist)
    return px.reshape(4, 2)


@pytest.mark.parametrize(("x", "y", "yaw"), [(0.3, 0.2, 0.5), (-1.0, -0.5, -2.9), (0.9, 0.5, 3.1)])
def test_ray_plane_pose_is_exact_on_exact_corners(x: float, y: float, yaw: float) -> None:
    """Noise-free corners at the configured height give the pose to micrometres."""
    cam = _camera()
    det = Detection(4, _pixels(x, y, yaw, 0.10, cam))
    [located] = locate_robots([det], {4: ROBOT}, cam, MODEL)
    assert located.method is LocateMethod.RAY_PLANE
    assert located.pose.x == pytest.approx(x, abs=1e-6)
    assert located.pose.y == pytest.approx(y, abs=1e-6)
    assert math.remainder(located.pose.yaw - yaw, math.tau) == pytest.approx(0, abs=1e-6)


def test_ray_plane_beats_per_marker_pnp_under_pixel_noise() -> None:
    """0.1 px corner noise: the PnP depth error leaks into x, y; ray–plane stays sub-mm."""
    cam = _camera()
    rng = np.random.default_rng(2)
    ray, pnp = [], []
    for _ in range(200):
        x, y, yaw = rng.uniform(-1, 1), rng.uniform(-0.5, 0.5), rng.uniform(-3, 3)
        corners = _pixels(x, y, yaw, 0.10, cam) + rng.normal(0, 0.1, (4, 2))
        [located] = locate_robots([Detection(4, corners)], {4: ROBOT}, cam, MODEL)
        ray.append(math.hypot(located.pose.x - x, located.pose.y - y))
        fallback = pnp_pose(corners, 0.11, cam, MODEL)
        pnp.append(math.hypot(fallback.x - x, fallback.y - y))
    assert np.sqrt(np.mean(np.square(ray))) < 0.0005
    assert np.sqrt(np.mean(np.square(pnp))) > 5 * np.sqrt(np.mean(np.square(ray)))


def test_marker_off_its_plane_falls_back_to_pnp() -> None:
    """A robot lifted 30 cm: the back-projected quad is not 11 cm wide, so PnP is used."""
    cam = _camera()
    det = Detection(4, _pixels(0.4, 0.1, 1.0, 0.40, cam))
    [located] = locate_robots([det], {4: ROBOT}, cam, MODEL)
    assert located.method is LocateMethod.PNP
    assert located.pose.x == pytest.approx(0.4, abs=1e-4)
    assert located.pose.y == pytest.approx(0.1, abs=1e-4)
    assert located.pose.yaw == pytest.approx(1.0, abs=1e-4)


def test_unconfigured_detections_are_skipped() -> None:
    """Only detections of configured robots produce poses."""
    cam = _camera()
    assert locate_robots([Detection(9, _pixels(0, 0, 0, 0.1, cam))], {4: ROBOT}, cam, MODEL) == []
