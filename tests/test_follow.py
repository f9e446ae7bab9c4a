"""Markers followed between frames without the detector: edge fits from where their motion puts
them, accepted only while their cells read as their id."""

from __future__ import annotations

import cv2
import numpy as np

from arena.model.dictionaries import ARENA_3X3_32, get_dictionary
from arena.vision.cells import CellReader
from arena.vision.detect import Detection, MarkerDetector

CELL = 12  # px per marker cell


def _scene(markers: dict[int, tuple[float, float, float]], dictionary: str = "DICT_4X4_1000"):
    """White floor with markers at (x, y) of their centre, turned by an angle (degrees), blurred
    and noisy; returns the image and each marker's exact corners (TL, TR, BR, BL)."""
    book = get_dictionary(dictionary)
    cells = book.markerSize + 2
    size = cells * CELL
    image = np.full((700, 1000), 235.0, np.float32)
    truth = {}
    for marker_id, (cx, cy, angle) in markers.items():
        tile = cv2.aruco.generateImageMarker(book, marker_id, size).astype(np.float32) * 0.8 + 25
        rot = cv2.getRotationMatrix2D((0.0, 0.0), -angle, 1.0)[:, :2]
        # Tile pixel centres u: the black square spans [-0.5, size - 0.5].
        src = np.array(
            [[-0.5, -0.5], [size - 0.5, -0.5], [size - 0.5, size - 0.5], [-0.5, size - 0.5]]
        )
        dst = (src - (size - 1) / 2) @ rot.T + (cx, cy)
        hom = cv2.getPerspectiveTransform(src.astype(np.float32), dst.astype(np.float32))
        cv2.warpPerspective(
            tile, hom, image.shape[::-1], dst=image, flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_TRANSPARENT,
        )  # fmt: skip
        truth[marker_id] = dst
    rng = np.random.default_rng(4)
    noisy = cv2.GaussianBlur(image, (0, 0), 0.8) + rng.normal(0, 3.0, image.shape)
    return np.clip(noisy, 0, 255).astype(np.uint8), truth


def test_cells_read_as_the_marker_and_as_nothing_else() -> None:
    image, truth = _scene({11: (300, 300, 0), 12: (650, 350, 30)})
    reader = CellReader(get_dictionary("DICT_4X4_1000"))
    quads = np.array([truth[11], truth[12]])
    assert reader.reads_as(image, quads, [11, 12]).tolist() == [True, True]
    assert reader.reads_as(image, quads, [12, 11]).tolist() == [False, False]
    # Upright is part of the id: the same square with its corners a quarter turn round.
    turned = np.roll(quads, 1, axis=1)
    assert reader.reads_as(image, turned, [11, 12]).tolist() == [False, False]
    # A cell off (a quad that slid onto other edges).
    shifted = quads + np.array([CELL, 0.0])
    assert reader.reads_as(image, shifted, [11, 12]).tolist() == [False, False]
    # Empty floor.
    empty = quads + np.array([0.0, 250.0])
    assert reader.reads_as(image, empty, [11, 12]).tolist() == [False, False]
    assert reader.reads_as(image, np.zeros((0, 4, 2)), []).tolist() == []


def test_a_covered_or_faint_marker_does_not_read() -> None:
    image, truth = _scene({11: (300, 300, 10)})
    reader = CellReader(get_dictionary("DICT_4X4_1000"))
    quad = truth[11][None]
    covered = image.copy()
    cv2.rectangle(covered, (300, 240), (380, 360), 40, -1)  # a hand over its right half
    assert not reader.reads_as(covered, quad, [11])[0]
    faint = (image.astype(np.float32) * 0.08 + 120).astype(np.uint8)  # ~17 levels of contrast
    assert not reader.reads_as(faint, quad, [11])[0]


def test_a_3x3_dictionary_reads_too() -> None:
    image, truth = _scene({5: (400, 300, 20)}, ARENA_3X3_32)
    reader = CellReader(get_dictionary(ARENA_3X3_32))
    assert reader.reads_as(image, truth[5][None], [5]).tolist() == [True]
    assert reader.reads_as(image, truth[5][None], [6]).tolist() == [False]


def test_markers_are_followed_from_where_they_were_expected() -> None:
    """Expected a few px and a couple of degrees off: found at their true corners."""
    image, truth = _scene({11: (300, 300, 3.0), 12: (700, 400, -40.0)})
    detector = MarkerDetector("DICT_4X4_1000")
    centre = truth[12].mean(axis=0)
    turn = cv2.getRotationMatrix2D((0.0, 0.0), 2.5, 1.0)[:, :2]
    expected = [
        Detection(11, truth[11] + (4.0, -3.0)),
        Detection(12, (truth[12] - centre) @ turn.T + centre + (-2.0, 3.5)),
    ]
    found, lost = detector.follow(image, expected)
    assert lost == []
    assert [d.marker_id for d in found] == [11, 12]
    for det in found:
        assert np.abs(det.corners - truth[det.marker_id]).max() < 0.1


def test_a_marker_gone_or_replaced_is_left_to_the_search() -> None:
    image, truth = _scene({13: (300, 300, 0.0), 14: (650, 300, 0.0)})
    detector = MarkerDetector("DICT_4X4_1000")
    expected = [
        Detection(11, truth[13] + 1.0),  # another marker where 11 was expected
        Detection(12, truth[14] + (0.0, 300.0)),  # nothing there any more
        Detection(14, truth[14] + 2.0),
    ]
    found, lost = detector.follow(image, expected)
    assert [d.marker_id for d in found] == [14]
    assert lost == expected[:2]
    assert detector.follow(image, []) == ([], [])
