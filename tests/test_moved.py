"""MoveWatch on exact projections: a camera moved is noticed after its frames in a row, a marker
moved alone or a shaded corner is not."""

from __future__ import annotations

import numpy as np

from arena.model.geometry import RigidTransform
from arena.vision.camera_model import CameraModel
from arena.vision.detect import Detection
from arena.vision.moved import MoveWatch
from arena.vision.world import WorldFrame

MODEL = CameraModel(
    np.array([[1400.0, 0, 960], [0, 1400.0, 540], [0, 0, 1]]), np.zeros(5), 1920, 1080
)
# Looking straight down from 2 m.
DOWN = RigidTransform(np.diag([1.0, -1.0, -1.0]), np.array([0.0, 0.0, 2.0]))


def square(x: float, y: float, size: float = 0.15) -> np.ndarray:
    h = size / 2
    return np.array([[x - h, y + h, 0], [x + h, y + h, 0], [x + h, y - h, 0], [x - h, y - h, 0]])


def shifted_by(dx: float, dy: float) -> RigidTransform:
    """The camera looking down, moved dx, dy along the image axes."""
    return RigidTransform(DOWN.rotation, DOWN.translation + np.array([dx, dy, 0.0]))


LAYOUT = {10: square(0.0, 0.0), 20: square(0.5, 0.3), 21: square(-0.4, -0.3)}
WORLD = WorldFrame(DOWN, 10, 0.1, markers=(10, 20, 21))


def seen(camera: RigidTransform, ids=(10, 20, 21), layout=LAYOUT) -> list[Detection]:
    detections = []
    for marker_id in ids:
        points = camera.apply(layout[marker_id])
        pixels = (points[:, :2] / points[:, 2:]) @ MODEL.matrix[:2, :2].T + MODEL.matrix[:2, 2]
        detections.append(Detection(marker_id, pixels))
    return detections


def test_a_camera_moved_is_noticed_after_its_frames_in_a_row() -> None:
    watch = MoveWatch(frames=5)
    assert not any(watch.step(WORLD, LAYOUT, seen(DOWN), MODEL) for _ in range(20))
    shifted = shifted_by(0.01, 0.0)  # 1 cm: 7 px
    moved = [watch.step(WORLD, LAYOUT, seen(shifted), MODEL) for _ in range(5)]
    assert moved == [False] * 4 + [True]


def test_frames_without_a_known_marker_count_neither_way_and_one_in_place_resets() -> None:
    watch = MoveWatch(frames=3)
    shifted = shifted_by(0.0, 0.02)
    assert not watch.step(WORLD, LAYOUT, seen(shifted), MODEL)
    assert not watch.step(WORLD, LAYOUT, [], MODEL)  # every marker covered
    assert not watch.step(WORLD, LAYOUT, seen(shifted), MODEL)
    assert watch.off == 2
    assert not watch.step(WORLD, LAYOUT, seen(DOWN), MODEL)  # back where it was
    assert watch.off == 0


def test_a_marker_moved_alone_or_a_shaded_corner_is_no_move() -> None:
    watch = MoveWatch(frames=3)
    kicked = {**LAYOUT, 20: square(0.54, 0.3)}
    assert not any(watch.step(WORLD, LAYOUT, seen(DOWN, layout=kicked), MODEL) for _ in range(10))
    only_origin = WorldFrame(DOWN, 10, 0.1, markers=(10,))
    shaded = seen(DOWN, ids=(10,))
    shaded[0].corners[2] += 9.0  # one corner off by 13 px
    assert not any(watch.step(only_origin, LAYOUT, shaded, MODEL) for _ in range(10))
    # A new lock starts the count again.
    shifted = shifted_by(0.02, 0.0)
    watch.step(WORLD, LAYOUT, seen(shifted), MODEL)
    watch.step(WORLD, LAYOUT, seen(shifted), MODEL)
    relocked = WorldFrame(shifted, 10, 0.1, markers=(10, 20, 21))
    assert not watch.step(relocked, LAYOUT, seen(shifted), MODEL) and watch.off == 0
