"""The robot camera's frame convention and projection (pure math, checked against OpenCV)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from arena.model.fpv import (
    CameraMount,
    Intrinsics,
    camera_centre,
    clip_near,
    floor_homography,
    project_world_points,
    world_to_camera,
)
from arena.model.types import Pose2D

INTR = Intrinsics(500.0, 502.0, 321.5, 238.0, 640, 480, 0.08, -0.22, 0.0008, -0.0005, 0.12)
# A typical robot: marker 0.10 m up, camera 7.5 cm ahead, 5 cm left, 5.5 cm below it.
MOUNT = CameraMount.on_robot(forward=0.075, right=-0.05, up=-0.055, marker_height_m=0.10)


def test_mount_up_is_counted_from_the_marker() -> None:
    assert MOUNT.height == pytest.approx(0.045)
    assert (MOUNT.forward, MOUNT.right, MOUNT.pitch) == (0.075, -0.05, 0.0)


def test_camera_centre_composes_the_robot_pose_with_the_offset() -> None:
    # Facing +y: forward is +y, right is +x, so 5 cm left of the marker is x - 0.05.
    centre = camera_centre(Pose2D(1.0, 2.0, math.pi / 2), MOUNT)
    np.testing.assert_allclose(centre, [0.95, 2.075, 0.045], atol=1e-12)


def test_a_floor_point_straight_ahead_projects_below_the_principal_point() -> None:
    pose = Pose2D(1.0, 2.0, math.pi / 2)
    ahead = np.array([[0.95, 2.075 + 1.0, 0.0]])  # 1 m ahead of the camera, on the floor
    ideal = project_world_points(ahead, pose, MOUNT, INTR, distorted=False)[0]
    np.testing.assert_allclose(ideal, [321.5, 238.0 + 502.0 * 0.045], atol=1e-9)
    # Distortion at this small radius moves it by a fraction of a pixel, outward for k1 > 0.
    real = project_world_points(ahead, pose, MOUNT, INTR)[0]
    assert 0 < real[1] - ideal[1] < 0.1


def test_image_x_is_the_robot_right_and_y_is_down() -> None:
    pose = Pose2D(0.0, 0.0, math.radians(30))
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    centre = camera_centre(pose, MOUNT)
    ahead = centre + np.array([c, s, 0.0])
    right = ahead + 0.2 * np.array([s, -c, 0.0])
    above = ahead + np.array([0.0, 0.0, 0.2])
    px = project_world_points(np.array([ahead, right, above]), pose, MOUNT, INTR, distorted=False)
    np.testing.assert_allclose(px[0], [INTR.cx, INTR.cy], atol=1e-9)
    assert px[1][0] == pytest.approx(INTR.cx + 0.2 * INTR.fx)
    assert px[2][1] == pytest.approx(INTR.cy - 0.2 * INTR.fy)


def test_positive_pitch_raises_the_view() -> None:
    pose = Pose2D(0.3, -0.2, 2.0)
    point = np.array([[0.3 + 2 * math.cos(2.0), -0.2 + 2 * math.sin(2.0), 0.0]])
    level = project_world_points(point, pose, MOUNT, INTR)[0]
    up = CameraMount(MOUNT.forward, MOUNT.right, MOUNT.height, pitch=math.radians(10))
    raised = project_world_points(point, pose, up, INTR)[0]
    assert raised[1] > level[1] + 50  # the floor sinks in the image


@pytest.mark.parametrize("yaw", [0.0, 1.1, -2.7, math.pi])
@pytest.mark.parametrize("pitch", [0.0, -0.2])
def test_projection_matches_opencv_project_points_with_distortion(yaw: float, pitch: float) -> None:
    pose = Pose2D(-0.4, 0.7, yaw)
    mount = CameraMount(MOUNT.forward, MOUNT.right, MOUNT.height, pitch)
    transform = world_to_camera(pose, mount)
    rng = np.random.default_rng(3)
    # Points in front of the camera spread over the field of view, on and above the floor.
    cam = np.column_stack(
        [rng.uniform(-0.5, 0.5, 200), rng.uniform(-0.35, 0.35, 200), np.ones(200)]
    )
    cam *= rng.uniform(0.2, 3.0, (200, 1))
    world = transform.inverse().apply(cam)
    ours = project_world_points(world, pose, mount, INTR)
    rvec, tvec = transform.rvec_tvec()
    theirs, _ = cv2.projectPoints(world, rvec, tvec, INTR.matrix, INTR.dist)
    np.testing.assert_allclose(ours, theirs.reshape(-1, 2), atol=1e-9)


def test_points_behind_the_camera_do_not_project() -> None:
    pose = Pose2D(0.0, 0.0, 0.0)
    px = project_world_points(np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), pose, MOUNT, INTR)
    assert np.all(np.isnan(px[0])) and np.all(np.isfinite(px[1]))


def test_floor_homography_is_the_undistorted_projection_of_floor_points() -> None:
    pose = Pose2D(0.2, 0.1, -0.8)
    hom = floor_homography(pose, MOUNT, INTR.matrix)
    floor = np.array([[0.9, -0.5], [1.5, -0.2], [0.5, -1.2]])
    via_h = cv2.perspectiveTransform(floor.reshape(-1, 1, 2), hom).reshape(-1, 2)
    world = np.column_stack([floor, np.zeros(3)])
    np.testing.assert_allclose(
        via_h, project_world_points(world, pose, MOUNT, INTR, False), atol=1e-9
    )


def test_clip_near_keeps_the_part_in_front() -> None:
    quad = np.array([[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0], [1.0, 0.0, 3.0], [-1.0, 0.0, 3.0]])
    clipped = clip_near(quad, 0.5)
    assert clipped.shape == (4, 3)
    assert clipped[:, 2].min() == pytest.approx(0.5)
    np.testing.assert_allclose(sorted(map(tuple, clipped[:, [0, 2]])),
                               [(-1, 0.5), (-1, 3), (1, 0.5), (1, 3)])  # fmt: skip
    assert clip_near(quad - [0, 0, 10], 0.5).shape == (0, 3)


def test_intrinsics_from_an_opencv_matrix_and_to_the_wire() -> None:
    got = Intrinsics.from_matrix(INTR.matrix, INTR.dist, 640, 480)
    assert got == INTR
    assert got.message() == {
        "fx": 500.0, "fy": 502.0, "cx": 321.5, "cy": 238.0, "width": 640, "height": 480,
        "dist": {"k1": 0.08, "k2": -0.22, "p1": 0.0008, "p2": -0.0005, "k3": 0.12},
    }  # fmt: skip
    assert Intrinsics.from_matrix(INTR.matrix, [0.1, 0.0, 0.0, 0.0], 640, 480).k1 == 0.1
    with pytest.raises(ValueError, match="5-coefficient"):
        Intrinsics.from_matrix(INTR.matrix, [0.1, 0, 0, 0, 0, 0.3, 0, 0], 640, 480)
    with pytest.raises(ValueError, match="positive"):
        Intrinsics(0.0, 500.0, 320.0, 240.0, 640, 480)
    with pytest.raises(ValueError, match="finite"):
        Intrinsics(500.0, 500.0, math.nan, 240.0, 640, 480)


def test_a_mount_must_be_finite_and_look_ahead() -> None:
    with pytest.raises(ValueError, match="finite"):
        CameraMount(0.0, math.nan, 0.05)
    with pytest.raises(ValueError, match="90"):
        CameraMount(0.0, 0.0, 0.05, pitch=-math.pi / 2)
