"""Real photos (OpenCV and AprilTag repositories): find exactly what their READMEs say is there."""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from arena.model.geometry import marker_object_points
from arena.vision.detect import APRILTAG_OFFSET_PX, MarkerDetector


def _custom_dictionary(path: Path) -> cv2.aruco.Dictionary:
    """A dictionary stored as OpenCV YAML (the tutorials' tutorial_dict.yml)."""
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    dictionary = cv2.aruco.Dictionary()
    dictionary.readDictionary(fs.root())
    fs.release()
    return dictionary


def _expected(csv_path: Path) -> dict[str, dict[int, np.ndarray]]:
    """Image -> id -> gold corners (TL, TR, BR, BL) from an expected_markers.csv."""
    out: dict[str, dict[int, np.ndarray]] = {}
    with csv_path.open(newline="") as fh:
        for row in csv.DictReader(fh):
            corners = [float(row[f"c{k}_{a}"]) for k in range(4) for a in "xy"]
            out.setdefault(row["image"], {})[int(row["marker_id"])] = np.reshape(corners, (4, 2))
    return out


CASES = [
    ("aruco", "singlemarkersoriginal.jpg", "DICT_6X6_250", 6),
    ("aruco", "gboriginal.png", None, 35),
    ("charuco", "choriginal.jpg", "DICT_6X6_250", 17),
    ("charuco", "chocclusion_original.jpg", "DICT_6X6_250", 13),
]


@pytest.mark.parametrize(("folder", "image", "dictionary", "count"), CASES)
def test_opencv_tutorial_photos(
    test_data: Path, folder: str, image: str, dictionary: str | None, count: int
) -> None:
    """Exactly the gold ids, every corner within the README's 1 px (OpenCV tutorial tests)."""
    gold = _expected(test_data / folder / "expected_markers.csv")[image]
    assert len(gold) == count
    detector = MarkerDetector(
        dictionary or _custom_dictionary(test_data / folder / "tutorial_dict.yml")
    )
    gray = cv2.imread(str(test_data / folder / image), cv2.IMREAD_GRAYSCALE)
    found = detector.search(gray)
    assert sorted(d.marker_id for d in found) == sorted(gold)
    for det in found:
        assert np.abs(det.corners - gold[det.marker_id]).max() <= 1.0 + 1e-6, det.marker_id
    # Refinement keeps every marker and stays near the integer-pixel gold corners.
    refined = detector.refine(gray, found)
    assert [d.marker_id for d in refined] == [d.marker_id for d in found]
    for det in refined:
        assert np.abs(det.corners - gold[det.marker_id]).max() < 2.0


def _nasa_references(txt: Path) -> list[np.ndarray]:
    """AprilTag-3 reference detections: `id, (x0 y0), (x1 y1), (x2 y2), (x3 y3)` per line."""
    refs = []
    for line in txt.read_text().splitlines():
        numbers = [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", line)]
        if len(numbers) == 9:
            assert int(numbers[0]) == 0  # README: every detection is id 0
            refs.append(np.reshape(numbers[1:], (4, 2)))
    return refs


@pytest.mark.parametrize(
    ("stem", "references"),
    [
        ("33369213973_9d9bb4cc96_c", 12),
        ("34085369442_304b6bafd9_c", 25),
        ("34139872896_defdb2f8d9_c", 10),
    ],
)
def test_nasa_apriltags_coincide_with_references(
    test_data: Path, stem: str, references: int
) -> None:
    """DICT_APRILTAG_36h11, careful path: each detection is a reference tag within 0.2 px.

    The README: OpenCV's AprilTag refinement finds a subset (8, 8, 9) of the references, each
    within 0.14 px. Our careful corners are in OpenCV's convention, so the half pixel is added
    back; corner order `ref = [cv[1], cv[0], cv[3], cv[2]]`.
    """
    folder = test_data / "apriltag" / "nasa_swarmathon"
    refs = _nasa_references(folder / f"{stem}.txt")
    assert len(refs) == references
    gray = cv2.imread(str(folder / f"{stem}.jpg"), cv2.IMREAD_GRAYSCALE)
    found = MarkerDetector("DICT_APRILTAG_36h11").detect_careful(gray)
    assert len(found) >= 8
    for det in found:
        assert det.marker_id == 0
        ours = np.roll(det.corners[::-1], 2, axis=0) + APRILTAG_OFFSET_PX
        assert min(np.abs(ours - ref).max() for ref in refs) < 0.2


def test_duckietown_rotation_set_gives_monotonic_yaw(test_data: Path) -> None:
    """One id-76 tag per image; its yaw follows the filename angle (README: ±5°, offset ~-3°).

    The README's own measurement deviates from angle + offset by up to 6°, so 6.5° is allowed
    around the median offset; the sign and the ordering must be right.
    """
    folder = test_data / "apriltag" / "duckietown_rotation"
    matrix = np.array([[329.8729619143081, 0, 528.0], [0, 332.94611303946357, 396.0], [0, 0, 1]])
    detector = MarkerDetector("DICT_APRILTAG_36h11")
    nominal, measured = [], []
    for angle in range(-70, 71, 10):
        gray = cv2.imread(str(folder / f"test_image_rotation_{angle}.png"), cv2.IMREAD_GRAYSCALE)
        found = detector.detect_careful(gray)
        assert [d.marker_id for d in found] == [76], angle
        ok, rvec, tvec = cv2.solvePnP(
            marker_object_points(0.065),
            found[0].corners,
            matrix,
            np.zeros(5),
            flags=cv2.SOLVEPNP_IPPE_SQUARE,
        )
        assert ok
        normal = cv2.Rodrigues(rvec)[0][:, 2]  # the tag's z axis in camera coordinates
        measured.append(math.degrees(math.atan2(normal[0], -normal[2])))
        nominal.append(angle)
        assert 0.19 < float(np.linalg.norm(tvec)) < 0.23  # README: 0.205-0.215 m
    offsets = np.array(measured) - np.array(nominal)
    assert np.all(np.diff(measured) > 0)
    assert -5.0 < float(np.median(offsets)) < 0.0
    assert np.max(np.abs(offsets - np.median(offsets))) < 6.5
