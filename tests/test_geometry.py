"""Pure geometry: rigid transforms, undistortion, ray–plane intersection, poses from corners."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from arena.model.geometry import (
    RigidTransform,
    average_rotations,
    intersect_rays_with_plane,
    marker_object_points,
    pose_from_corners,
    rotation_angle_between,
    square_side_lengths,
    undistort_to_normalized,
    yaw_of_rotation,
)

MATRIX = np.array([[1400.0, 0, 966.0], [0, 1402.0, 535.5], [0, 0, 1]])
BARREL = np.array([-0.12, 0.04, 0.0005, -0.0004, 0.0])


def _camera(tilt_deg: float = 10.0) -> RigidTransform:
    """A camera 2 m above (0, -0.35), looking down with a tilt."""
    down = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    rot = cv2.Rodrigues(np.array([math.radians(tilt_deg), 0.0, 0.0]))[0] @ down
    centre = np.array([0.1, -0.35, 2.0])
    return RigidTransform(rot, -rot @ centre)


def _square(x: float, y: float, yaw: float, size: float, z: float) -> np.ndarray:
    """World corners (TL, TR, BR, BL) of a marker whose +y points along `yaw`."""
    c, s = math.cos(yaw - math.pi / 2), math.sin(yaw - math.pi / 2)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return marker_object_points(size) @ rot.T + [x, y, z]


def test_rigid_transform_inverse_and_compose_round_trip() -> None:
    """T⁻¹ ∘ T is the identity and compose applies the inner transform first."""
    a = RigidTransform.from_rvec_tvec(np.array([0.3, -0.2, 1.1]), np.array([0.5, -1.0, 2.0]))
    b = RigidTransform.from_rvec_tvec(np.array([-0.1, 0.4, 0.2]), np.array([0.0, 0.3, -0.7]))
    pts = np.array([[0.1, 0.2, 0.3], [-1.0, 2.0, 0.5]])
    np.testing.assert_allclose(a.inverse().apply(a.apply(pts)), pts, atol=1e-12)
    np.testing.assert_allclose(a.compose(b).apply(pts), a.apply(b.apply(pts)), atol=1e-12)
    rvec, tvec = a.rvec_tvec()
    np.testing.assert_allclose(rvec, [0.3, -0.2, 1.1], atol=1e-12)
    np.testing.assert_allclose(tvec, [0.5, -1.0, 2.0], atol=1e-12)


def test_undistort_inverts_projection_even_at_the_image_corners() -> None:
    """Iterating to convergence: projecting the undistorted rays gives the pixels back exactly."""
    pixels = np.array([[0.0, 0.0], [1919.0, 1079.0], [960.0, 540.0], [30.0, 1050.0]])
    norm = undistort_to_normalized(pixels, MATRIX, BARREL)
    back, _ = cv2.projectPoints(
        np.column_stack([norm, np.ones(4)]), np.zeros(3), np.zeros(3), MATRIX, BARREL
    )
    np.testing.assert_allclose(back.reshape(-1, 2), pixels, atol=1e-6)


def test_ray_plane_recovers_points_at_marker_height() -> None:
    """Pixels of points on z = 0.1 back-project to the same world points."""
    cam = _camera()
    world = np.array([[0.4, 0.2, 0.1], [-0.9, 0.5, 0.1], [1.1, -0.6, 0.1]])
    rvec, tvec = cam.rvec_tvec()
    pixels, _ = cv2.projectPoints(world, rvec, tvec, MATRIX, BARREL)
    norm = undistort_to_normalized(pixels.reshape(-1, 2), MATRIX, BARREL)
    np.testing.assert_allclose(intersect_rays_with_plane(norm, cam, 0.1), world, atol=1e-9)


def test_ray_plane_cuts_each_point_with_its_own_height() -> None:
    """(N,) heights: each point on its own plane (a frame's robots of different heights)."""
    cam = _camera()
    world = np.array([[0.4, 0.2, 0.1], [-0.9, 0.5, 0.0], [1.1, -0.6, 0.25]])
    rvec, tvec = cam.rvec_tvec()
    pixels, _ = cv2.projectPoints(world, rvec, tvec, MATRIX, BARREL)
    norm = undistort_to_normalized(pixels.reshape(-1, 2), MATRIX, BARREL)
    cut = intersect_rays_with_plane(norm, cam, world[:, 2])
    np.testing.assert_allclose(cut, world, atol=1e-9)


def test_ray_plane_rejects_rays_that_miss_the_plane() -> None:
    """A plane above the camera or a ray parallel to it gives NaN rows, not garbage."""
    cam = _camera(tilt_deg=0.0)
    above = intersect_rays_with_plane(np.array([[0.0, 0.0]]), cam, 3.0)
    assert np.all(np.isnan(above))
    side = _camera(tilt_deg=90.0)  # optical axis horizontal
    parallel = intersect_rays_with_plane(np.array([[0.0, 0.0]]), side, 0.0)
    assert np.all(np.isnan(parallel))


@pytest.mark.parametrize("yaw", [0.0, 0.7, math.pi / 2, 2.5, math.pi, -math.pi + 1e-6, -2.0])
def test_pose_from_corners_centre_and_yaw(yaw: float) -> None:
    """Centre is the marker centre and yaw follows the marker's +y, wrapped into (-pi, pi]."""
    pose = pose_from_corners(_square(0.3, -0.2, yaw, 0.11, 0.1))
    assert pose.x == pytest.approx(0.3, abs=1e-12)
    assert pose.y == pytest.approx(-0.2, abs=1e-12)
    assert -math.pi < pose.yaw <= math.pi
    assert math.remainder(pose.yaw - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_pose_from_corners_is_not_rounded() -> None:
    """Small yaw differences survive (the seeds rounded yaw to 3 degrees)."""
    a = pose_from_corners(_square(0, 0, 0.1000, 0.11, 0))
    b = pose_from_corners(_square(0, 0, 0.1001, 0.11, 0))
    assert b.yaw - a.yaw == pytest.approx(1e-4, rel=1e-6)


def test_rotation_averaging_and_angle() -> None:
    """The mean of symmetric perturbations is the centre rotation."""
    centre = cv2.Rodrigues(np.array([0.2, -0.1, 0.4]))[0]
    d = [cv2.Rodrigues(v)[0] for v in (np.array([0.01, 0, 0]), np.array([-0.01, 0, 0]))]
    mean = average_rotations([centre @ d[0], centre @ d[1]])
    assert rotation_angle_between(mean, centre) < 1e-6
    assert rotation_angle_between(centre, centre @ d[0]) == pytest.approx(0.01, rel=1e-6)


def test_square_sides_and_yaw_of_rotation() -> None:
    """Side lengths of a back-projected square and the yaw of a marker frame."""
    np.testing.assert_allclose(square_side_lengths(_square(1, 1, 0.3, 0.11, 0)), 0.11, atol=1e-12)
    rot = cv2.Rodrigues(np.array([0.0, 0.0, 0.5]))[0]  # marker +y rotated 0.5 rad from world +y
    assert yaw_of_rotation(rot) == pytest.approx(math.pi / 2 + 0.5)
