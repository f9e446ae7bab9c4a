"""First-person rendering: landmarks, edges and robots appear where the projection says."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from arena.config import load_config
from arena.model.fpv import Intrinsics, camera_centre, project_world_points
from arena.model.types import Pose2D
from arena.sim.fpv.camera import write_calibration
from arena.sim.fpv.floor import FloorTexture
from arena.sim.fpv.renderer import FpvRenderer
from arena.sim.fpv.world import (
    DEFAULT_INTRINSICS,
    DEFAULT_MOUNT,
    DEMO_LANDMARKS,
    DEMO_WORLD,
    Landmark,
    RobotBox,
    world_from_config,
)
from arena.vision.camera_model import CameraModel
from tests.fpv_kit import centroid, colour_mask

LANDMARKS = {lm.name: lm for lm in DEMO_LANDMARKS}


@pytest.fixture(scope="module")
def renderer() -> FpvRenderer:
    return FpvRenderer(FloorTexture(DEMO_WORLD), DEFAULT_INTRINSICS, DEFAULT_MOUNT)


def _decoded(renderer: FpvRenderer, pose: Pose2D, others=()) -> np.ndarray:
    """The frame as a client gets it: through JPEG."""
    return cv2.imdecode(np.frombuffer(renderer.jpeg(pose, others), np.uint8), cv2.IMREAD_COLOR)


def _expected_mask(landmark: Landmark, pose: Pose2D) -> np.ndarray:
    """The landmark's outline projected by the model (with distortion), filled."""
    intr = DEFAULT_INTRINSICS
    mask = np.zeros((intr.height, intr.width), np.uint8)
    for outline in landmark.outlines(256):
        world = np.column_stack([outline, np.zeros(len(outline))])
        pixels = project_world_points(world, pose, DEFAULT_MOUNT, intr)
        assert np.all(np.isfinite(pixels))
        cv2.fillPoly(mask, [np.round(pixels * 16).astype(np.int32)], 1, cv2.LINE_8, shift=4)
    return mask > 0


def _looking_at(landmark: Landmark, yaw: float, distance: float, bearing: float) -> Pose2D:
    """A robot pose facing `yaw` whose camera sees the landmark `distance` away, `bearing` right."""
    offset = camera_centre(Pose2D(0.0, 0.0, yaw), DEFAULT_MOUNT)[:2]
    look = yaw - bearing
    cam = np.array([landmark.x, landmark.y]) - distance * np.array([math.cos(look), math.sin(look)])
    x, y = cam - offset
    return Pose2D(float(x), float(y), yaw)


@pytest.mark.parametrize(
    ("name", "yaw", "distance", "bearing"),
    [
        ("red-disc", 0.0, 0.35, 0.0),  # straight ahead
        ("red-disc", 2.4, 0.30, 0.35),  # turned, off to the right
        ("blue-disc", -1.9, 0.25, -0.4),  # turned the other way, to the left, close
        ("green-cross", 0.8, 0.40, 0.2),
        ("magenta-cross", -2.9, 0.45, -0.25),
    ],
)
def test_a_painted_landmark_appears_where_the_projection_says(
    renderer: FpvRenderer, name: str, yaw: float, distance: float, bearing: float
) -> None:
    landmark = LANDMARKS[name]
    pose = _looking_at(landmark, yaw, distance, bearing)
    image = _decoded(renderer, pose)
    seen = centroid(colour_mask(image, landmark.colour))
    expected = centroid(_expected_mask(landmark, pose))
    assert np.linalg.norm(seen - expected) <= 2.0, (seen, expected)
    # Off-centre ones really are off-centre: the test exercises the lens model's edges.
    if abs(bearing) > 0.3:
        assert abs(expected[0] - DEFAULT_INTRINSICS.cx) > 150


def _ahead(pose: Pose2D, distance: float) -> Pose2D:
    """A pose `distance` ahead of the camera of a robot at `pose`, facing it."""
    cam = camera_centre(pose, DEFAULT_MOUNT)
    return Pose2D(
        float(cam[0] + distance * math.cos(pose.yaw)),
        float(cam[1] + distance * math.sin(pose.yaw)),
        pose.yaw + math.pi / 2,
    )


def test_a_robot_in_between_hides_a_landmark(renderer: FpvRenderer) -> None:
    landmark = LANDMARKS["red-disc"]
    pose = _looking_at(landmark, 0.6, 0.5, 0.0)
    visible = colour_mask(_decoded(renderer, pose), landmark.colour).sum()
    assert visible > 500
    blocker = RobotBox(_ahead(pose, 0.25))
    image = _decoded(renderer, pose, [blocker])
    assert colour_mask(image, landmark.colour).sum() < 10
    # Where the disc was, the box's blue shows (faces are shaded copies of its colour).
    u, v = np.round(centroid(_expected_mask(landmark, pose))).astype(int)
    b, g, r = image[v, u].astype(int)
    assert b > r + 30 and b > g + 20
    # A robot off to the side hides nothing.
    aside = RobotBox(_ahead(Pose2D(pose.x, pose.y, pose.yaw + 0.6), 0.25))
    assert colour_mask(_decoded(renderer, pose, [aside]), landmark.colour).sum() > 0.9 * visible


def test_a_robot_box_covers_its_projected_outline(renderer: FpvRenderer) -> None:
    pose = Pose2D(-0.3, 0.3, -0.4)
    box = RobotBox(_ahead(pose, 0.6), height=0.10)
    image = _decoded(renderer, pose, [box])
    c, s = math.cos(box.pose.yaw), math.sin(box.pose.yaw)
    # Points well inside the box's near-side face and its top edge's middle.
    inside = []
    for fx, fy in ((0.0, 0.0), (0.25, 0.0), (-0.25, 0.0)):
        for fz in (0.3, 0.6):
            local = np.array([fx * box.length, fy * box.width])
            x = box.pose.x + c * local[0] - s * local[1]
            y = box.pose.y + s * local[0] + c * local[1]
            inside.append([x, y, fz * box.height])
    # Pushed towards the camera by half the box: on the face nearest to it.
    cam = camera_centre(pose, DEFAULT_MOUNT)
    toward = (cam[:2] - [box.pose.x, box.pose.y]) / np.linalg.norm(
        cam[:2] - [box.pose.x, box.pose.y]
    )
    pts = np.array(inside) + np.r_[toward * box.length * 0.45, 0.0]
    pixels = np.round(project_world_points(pts, pose, DEFAULT_MOUNT, DEFAULT_INTRINSICS)).astype(
        int
    )
    for u, v in pixels:
        b, _, r = image[v, u].astype(int)
        assert b > r + 20, (u, v, image[v, u])


def test_the_arena_edge_tape_is_where_the_bounds_project(renderer: FpvRenderer) -> None:
    # Facing the +x edge (x = 1.2) from 0.5 m: the tape crosses the image centre column.
    pose = Pose2D(0.7 - DEFAULT_MOUNT.forward, 0.1 - DEFAULT_MOUNT.right, 0.0)
    image = cv2.cvtColor(_decoded(renderer, pose), cv2.COLOR_BGR2GRAY).astype(int)
    column = image[:, round(DEFAULT_INTRINSICS.cx)]
    edge = project_world_points(
        np.array([[1.2, 0.1, 0.0]]), pose, DEFAULT_MOUNT, DEFAULT_INTRINSICS
    )
    row = round(edge[0, 1])
    assert column[row] > 215  # white tape
    assert column[row + 8] < 200 and column[row - 8] < 200  # floor before it, floor beyond it


def test_above_the_horizon_is_the_wall(renderer: FpvRenderer) -> None:
    image = _decoded(renderer, Pose2D(0.0, 0.0, 0.3))
    horizon = DEFAULT_INTRINSICS.cy
    wall = image[: int(horizon) - 40].reshape(-1, 3).astype(int)
    assert np.all(wall[:, 0] > wall[:, 2])  # bluish grey everywhere above the floor


def test_a_robot_box_straddling_the_camera_plane_is_clipped_not_mirrored(
    renderer: FpvRenderer,
) -> None:
    pose = Pose2D(0.0, 0.0, 0.0)
    cam = camera_centre(pose, DEFAULT_MOUNT)
    # A box whose centre is beside the camera, half of it behind: only the right side is covered.
    box = RobotBox(Pose2D(float(cam[0]), float(cam[1] - 0.12), 0.0), length=0.3, width=0.1)
    image = _decoded(renderer, pose, [box]).astype(int)
    # Its near face recedes from beyond the right edge to 15 cm ahead, at u ~ 564.
    right = image[60:380, 600:].reshape(-1, 3)
    left = image[60:380, :40].reshape(-1, 3)
    assert np.mean(right[:, 0] > right[:, 2] + 30) > 0.97
    assert np.mean(left[:, 0] > left[:, 2] + 30) < 0.05


def test_floor_markers_are_painted_upright_where_they_lie() -> None:
    floor = FloorTexture(DEMO_WORLD)
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_1000))
    corners, ids, _ = detector.detectMarkers(cv2.cvtColor(floor.image, cv2.COLOR_BGR2GRAY))
    assert ids is not None and ids.ravel().tolist() == [10]
    quad = corners[0].reshape(4, 2)  # TL, TR, BR, BL as printed
    np.testing.assert_allclose(quad.mean(axis=0), floor.pixel(0.0, 0.0), atol=0.5)
    side = 0.15 * DEMO_WORLD.px_per_m
    np.testing.assert_allclose(quad[1] - quad[0], [side, 0.0], atol=1.0)  # printed top along +x
    assert quad[3][1] > quad[0][1]  # and its bottom towards -y (down in the map)


def test_the_simulated_camera_calibration_file_reads_back_exactly(tmp_path: Path) -> None:
    model = CameraModel.load(write_calibration(tmp_path / "fpv" / "calibration.yaml"))
    got = Intrinsics.from_matrix(model.matrix, model.dist, model.width, model.height)
    assert got == DEFAULT_INTRINSICS


def test_a_corner_markers_arena_paints_its_markers_at_the_rectangle_corners(tmp_path: Path) -> None:
    (tmp_path / "arena.toml").write_text(
        '[markers]\ndictionary = "DICT_4X4_50"\n[world]\nframe = "corner_markers"\n'
        "corner_markers = { bottom_left = 31, bottom_right = 32, top_left = 9, top_right = 20 }\n"
        "corner_marker_size_m = 0.046\nwidth_m = 0.889\nheight_m = 0.508\n",
        encoding="utf-8",
    )
    world = world_from_config(load_config(tmp_path / "arena.toml"))
    assert (world.bounds.x_max, world.bounds.y_max) == (0.889, 0.508)
    assert world.landmarks == ()  # the demo's landmarks all lie outside this small arena
    floor = FloorTexture(world)
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    corners, ids, _ = detector.detectMarkers(cv2.cvtColor(floor.image, cv2.COLOR_BGR2GRAY))
    found = {int(i): c.reshape(4, 2) for i, c in zip(ids.ravel(), corners, strict=True)}
    # Outer corners (TL, TR, BR, BL as printed): bottom-left's BL at (0, 0), and so on.
    for marker_id, corner, point in ((31, 3, (0, 0)), (32, 2, (0.889, 0)),
                                     (9, 0, (0, 0.508)), (20, 1, (0.889, 0.508))):  # fmt: skip
        # A detected corner sits on the outer edge of the black border's outermost pixels.
        np.testing.assert_allclose(found[marker_id][corner], floor.pixel(*point), atol=1.0)


def test_a_world_needs_bounds(tmp_path: Path) -> None:
    (tmp_path / "arena.toml").write_text("", encoding="utf-8")
    with pytest.raises(ValueError, match="bounds_m"):
        world_from_config(load_config(tmp_path / "arena.toml"))


def test_the_far_floor_is_supersampled_along_the_view() -> None:
    # The edge tape 1.3 m ahead is 0.3 px tall: sampled once per pixel it breaks into dashes.
    floor = FloorTexture(DEMO_WORLD)
    pose = Pose2D(1.2 - 1.3 - DEFAULT_MOUNT.forward, 0.1 - DEFAULT_MOUNT.right, 0.1)
    ys = np.linspace(-0.3, 0.5, 400)
    tape = np.column_stack([np.full_like(ys, 1.2), ys, np.zeros_like(ys)])
    pixels = project_world_points(tape, pose, DEFAULT_MOUNT, DEFAULT_INTRINSICS)
    pixels = np.round(pixels[(pixels[:, 0] > 5) & (pixels[:, 0] < 635)]).astype(int)
    spread = {}
    for k in (1, 2):
        renderer = FpvRenderer(floor, DEFAULT_INTRINSICS, DEFAULT_MOUNT, noise_sigma=0.0,
                               far_supersample=k)  # fmt: skip
        gray = cv2.cvtColor(renderer.render(pose), cv2.COLOR_BGR2GRAY).astype(float)
        spread[k] = gray[pixels[:, 1], pixels[:, 0]].std()
    assert spread[2] < 0.6 * spread[1], spread
    with pytest.raises(ValueError, match="far_supersample"):
        FpvRenderer(floor, DEFAULT_INTRINSICS, DEFAULT_MOUNT, far_supersample=0)
