"""The floor-marker map's math on synthetic views: the bundle adjustment against known truth
under pixel noise, views tied to the frame only through the map, a bumped marker's observation
dropped, and placing a camera by every known marker it sees (a moved one left out)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from arena.model.geometry import RigidTransform, marker_object_points
from arena.vision.camera_model import CameraModel
from arena.vision.floor_map import (
    FloorMapError,
    MappedMarker,
    MapView,
    average_corners,
    build_map,
    extrinsics_from_floor,
)

MODEL = CameraModel(
    np.array([[1400.0, 0, 966], [0, 1400, 536], [0, 0, 1]]),
    np.array([-0.06, 0.015, 0.0004, -0.0003, 0.0]),
    1920,
    1080,
)
ORIGIN = {10: marker_object_points(0.15)}
SIZE = 0.15
# Four map markers around the origin, as an operator lays them: anywhere, at any angle.
TRUTH = {
    20: MappedMarker(20, -0.85, 0.42, 0.3, SIZE),
    21: MappedMarker(21, 0.9, 0.45, -1.2, SIZE),
    22: MappedMarker(22, 0.88, -0.4, 2.5, SIZE),
    23: MappedMarker(23, -0.8, -0.45, -2.9, SIZE),
}


def camera_over(x: float, y: float, height: float = 2.0, tilt_deg: float = 8.0) -> RigidTransform:
    """A camera `height` m up, tilted about its x axis, its optical axis through (x, y)."""
    down = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    rotation = cv2.Rodrigues(np.array([math.radians(tilt_deg), 0.0, 0.0]))[0] @ down
    axis = rotation[2]
    centre = np.array([x, y, 0.0]) - axis * height / -axis[2]
    return RigidTransform(rotation, -rotation @ centre)


def project(layout: dict[int, np.ndarray], camera: RigidTransform) -> dict[int, np.ndarray]:
    """Pixel corners of every marker in front of the camera and inside the image."""
    rvec, tvec = camera.rvec_tvec()
    seen = {}
    for marker_id, world in layout.items():
        pixels, _ = cv2.projectPoints(world, rvec, tvec, MODEL.matrix, MODEL.dist)
        pixels = pixels.reshape(4, 2)
        if np.all(pixels >= 0) and np.all(pixels < [1920, 1080]):
            seen[marker_id] = pixels
    return seen


def noisy(corners: dict[int, np.ndarray], sigma: float, rng: np.random.Generator):
    return {i: c + rng.normal(0.0, sigma, c.shape) for i, c in corners.items()}


def everything() -> dict[int, np.ndarray]:
    return {**ORIGIN, **{i: m.corners() for i, m in TRUTH.items()}}


def position_error(mapped: MappedMarker) -> float:
    truth = TRUTH[mapped.marker_id]
    return math.hypot(mapped.x - truth.x, mapped.y - truth.y)


@pytest.mark.parametrize(("sigma_px", "most_m"), [(0.0, 1e-7), (0.02, 0.5e-3)])
def test_one_camera_maps_every_marker_it_sees(sigma_px: float, most_m: float) -> None:
    """Exact without noise; with the noise of corners averaged over frames (0.02 px), within
    half a millimetre a metre from the origin (the origin's own yaw is the error left)."""
    rng = np.random.default_rng(3)
    camera = camera_over(0.0, 0.0)
    views = [MapView("top", MODEL, noisy(project(everything(), camera), sigma_px, rng))]
    floor_map = build_map(views, ORIGIN, sorted(TRUTH), SIZE, "origin_marker 10 0.15", 0.0)
    assert sorted(m.marker_id for m in floor_map.markers) == sorted(TRUTH)
    for mapped in floor_map.markers:
        assert position_error(mapped) < most_m, mapped
        assert abs(mapped.yaw - TRUTH[mapped.marker_id].yaw) < math.radians(0.05)
    assert floor_map.residual_px < 0.05
    assert floor_map.dropped == ()


def test_a_camera_without_the_origin_is_tied_to_the_world_through_the_map() -> None:
    """Two cameras side by side: the second sees only map markers shared with the first."""
    layout = {
        **ORIGIN,
        20: MappedMarker(20, 0.7, 0.3, 0.4, SIZE).corners(),
        21: MappedMarker(21, 0.75, -0.35, -0.3, SIZE).corners(),
        22: MappedMarker(22, 1.9, 0.35, 1.0, SIZE).corners(),
        23: MappedMarker(23, 2.0, -0.3, -2.0, SIZE).corners(),
    }
    left, right = camera_over(0.3, 0.0), camera_over(1.6, 0.0)
    rng = np.random.default_rng(4)
    left_seen, right_seen = project(layout, left), project(layout, right)  # noise: 0.02 px
    assert 10 in left_seen and 10 not in right_seen
    assert {20, 21} <= set(left_seen) & set(right_seen)
    views = [
        MapView("left", MODEL, noisy(left_seen, 0.02, rng)),
        MapView("right", MODEL, noisy(right_seen, 0.02, rng)),
    ]
    floor_map = build_map(views, ORIGIN, [20, 21, 22, 23], SIZE, "origin", 0.0)
    for marker_id, truth in layout.items():
        if marker_id == 10:
            continue
        mapped = floor_map.marker(marker_id)
        assert mapped is not None
        centre = mapped.corners().mean(axis=0)
        assert np.linalg.norm(centre - truth.mean(axis=0)) < 1e-3
    # The right camera, placed by the map alone, is where it is.
    fix = extrinsics_from_floor(views[1].corners, floor_map.layout(), MODEL)
    placed = fix.world_to_camera.inverse().translation
    assert np.linalg.norm(placed - right.inverse().translation) < 5e-3


def test_markers_no_camera_ties_to_the_frame_are_left_out() -> None:
    rng = np.random.default_rng(5)
    camera = camera_over(0.0, 0.0)
    seen = noisy(project(everything(), camera), 0.05, rng)
    floor_map = build_map([MapView("top", MODEL, seen)], ORIGIN, [20, 21, 22, 23, 99], SIZE, "o", 0)
    assert floor_map.marker(99) is None
    with pytest.raises(FloorMapError, match="world frame"):
        build_map([MapView("top", MODEL, {20: seen[20]})], ORIGIN, [20], SIZE, "o", 0)


def test_a_marker_bumped_in_one_view_is_dropped_from_that_view() -> None:
    """Two views of the same camera; in one, marker 21 lies 2 cm away: that observation goes."""
    rng = np.random.default_rng(6)
    camera = camera_over(0.0, 0.0)
    first = noisy(project(everything(), camera), 0.05, rng)
    bumped = everything()
    bumped[21] = MappedMarker(21, 0.92, 0.45, -1.2, SIZE).corners()
    second = noisy(project(bumped, camera), 0.05, rng)
    views = [MapView("a", MODEL, first), MapView("b", MODEL, second), MapView("c", MODEL, first)]
    floor_map = build_map(views, ORIGIN, sorted(TRUTH), SIZE, "o", 0)
    assert floor_map.dropped == (("b", 21),)
    for mapped in floor_map.markers:
        assert position_error(mapped) < 1e-3


def test_the_map_places_a_camera_better_than_the_origin_alone() -> None:
    """Noisy corners: the tilt from one 15 cm marker is poor; five markers pin it."""
    camera = camera_over(0.0, 0.0)
    rng = np.random.default_rng(7)
    alone, mapped = [], []
    for _ in range(20):
        seen = noisy(project(everything(), camera), 0.1, rng)
        fix_alone = extrinsics_from_floor({10: seen[10]}, ORIGIN, MODEL)
        fix_map = extrinsics_from_floor(seen, everything(), MODEL, trusted=[10])
        truth = camera.inverse().translation
        alone.append(np.linalg.norm(fix_alone.world_to_camera.inverse().translation - truth))
        mapped.append(np.linalg.norm(fix_map.world_to_camera.inverse().translation - truth))
        assert fix_map.used == (10, 20, 21, 22, 23)
    assert np.sqrt(np.mean(np.square(mapped))) < np.sqrt(np.mean(np.square(alone))) / 3


def test_a_moved_map_marker_is_left_out_of_the_camera_fix() -> None:
    camera = camera_over(0.0, 0.0)
    rng = np.random.default_rng(8)
    now = everything()
    now[22] = MappedMarker(22, 0.85, -0.43, 2.5, SIZE).corners()  # pushed ~4 cm
    seen = noisy(project(now, camera), 0.05, rng)
    fix = extrinsics_from_floor(seen, everything(), MODEL, trusted=[10])
    assert fix.outliers == (22,)
    assert fix.used == (10, 20, 21, 23)
    assert (
        np.linalg.norm(fix.world_to_camera.inverse().translation - camera.inverse().translation)
        < 2e-3
    )


def test_a_single_marker_fix_matches_the_multi_marker_one() -> None:
    """A camera that sees one map marker only (rotated, away from the origin) is placed by it."""
    camera = camera_over(0.0, 0.0, tilt_deg=4.0)
    seen = project(everything(), camera)
    fix = extrinsics_from_floor({21: seen[21]}, everything(), MODEL)
    assert fix.used == (21,)
    assert (
        np.linalg.norm(fix.world_to_camera.inverse().translation - camera.inverse().translation)
        < 1e-6
    )


def test_average_corners_leaves_out_a_frame_far_off() -> None:
    rng = np.random.default_rng(9)
    corners = project(everything(), camera_over(0.0, 0.0))
    frames = [noisy(corners, 0.05, rng) for _ in range(9)]
    frames.append({10: corners[10] + 30.0})
    averaged, used = average_corners(frames)
    assert np.max(np.abs(averaged[10] - corners[10])) < 0.1
    assert set(averaged) == set(corners)
    assert used == 9
