"""Printable PDFs rendered back with pdftoppm: markers and boards at exact physical size."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from arena.__main__ import main
from arena.model.dictionaries import get_dictionary
from arena_calibration.boards import parse_board
from arena_calibration.io import load_calibration
from arena_calibration.synthetic import PinholeCamera, Texture, write_views

DPI = 150
MM_PER_PX = 25.4 / DPI


def _render(pdf: Path, dpi: int = DPI) -> list[np.ndarray]:
    """Every page of `pdf` as a grayscale image at `dpi` (fails, never skips, without poppler)."""
    if shutil.which("pdftoppm") is None or shutil.which("pdftotext") is None:
        pytest.fail("pdftoppm/pdftotext not found: run `make test` (installs poppler-utils)")
    prefix = pdf.with_suffix("")
    subprocess.run(["pdftoppm", "-r", str(dpi), "-gray", "-png", str(pdf), str(prefix)], check=True)
    pages = sorted(pdf.parent.glob(f"{prefix.name}-*.png"))
    return [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in pages]


def _markers(image: np.ndarray, dictionary: str) -> dict[int, np.ndarray]:
    """Detected marker corners by id."""
    detector = cv2.aruco.ArucoDetector(get_dictionary(dictionary))
    corners, ids, _ = detector.detectMarkers(image)
    return (
        {}
        if ids is None
        else {int(i): c.reshape(4, 2) for i, c in zip(ids.ravel(), corners, strict=True)}
    )


def _dashed_rows(image: np.ndarray) -> int:
    """Rows that hold a grey dashed line: many grey runs separated by white gaps."""
    grey = (image > 90) & (image < 230)
    runs = (np.diff(grey.astype(np.int8), axis=1) == 1).sum(axis=1)
    return int(((runs > 15) & (grey.mean(axis=1) > 0.2)).sum())


def _side_mm(corners: np.ndarray) -> float:
    """Mean side length of a detected square, in mm on paper."""
    return float(np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1).mean()) * MM_PER_PX


@pytest.mark.parametrize(
    ("dictionary", "ids", "size_mm", "page", "pages", "per_page_size"),
    [
        ("DICT_4X4_1000", "10-13", 110.0, "A4", 4, (210, 297)),
        ("ARENA_3X3_32", "0-31", 40.0, "A4", 3, (297, 210)),
        ("DICT_3X3_32", "0-31", 40.0, "A4", 3, (297, 210)),
        ("DICT_6X6_250", "1,4,7-9", 60.0, "Letter", 1, (215.9, 279.4)),
        ("DICT_APRILTAG_36h11", "0-5", 70.0, "A3", 1, (297, 420)),
    ],
)
def test_marker_pdf_scale_and_ids(
    tmp_path: Path, dictionary, ids, size_mm, page, pages, per_page_size
) -> None:
    """Each marker is detected with its id and measures its size within 0.5 mm on paper."""
    code = main(
        [
            "calibrate",
            "markers",
            "--dictionary",
            dictionary,
            "--ids",
            ids,
            "--size-mm",
            str(size_mm),
            "--page",
            page,
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    (pdf,) = tmp_path.glob("markers_*.pdf")
    rendered = _render(pdf)
    assert len(rendered) == pages
    height_px, width_px = rendered[0].shape
    assert abs(width_px * MM_PER_PX - per_page_size[0]) < 1.0
    assert abs(height_px * MM_PER_PX - per_page_size[1]) < 1.0
    found: dict[int, np.ndarray] = {}
    for image in rendered:
        found.update(_markers(image, dictionary))
    expected = set()
    for part in ids.split(","):
        low, _, high = part.partition("-")
        expected.update(range(int(low), int(high or low) + 1))
    assert set(found) == expected
    assert _dashed_rows(rendered[0]) >= 2  # cut lines above and below the first row of tiles
    for corners in found.values():
        assert abs(_side_mm(corners) - size_mm) < 0.5
    # Every marker sits in a white quiet zone of at least one module (and 3 mm) on each side.
    quiet_px = max(size_mm / (get_dictionary(dictionary).markerSize + 2), 3.0) / MM_PER_PX
    for image in rendered:
        for corners in _markers(image, dictionary).values():
            (x0, y0), (x1, y1) = corners.min(axis=0), corners.max(axis=0)
            ring = np.zeros(image.shape, bool)
            top, bottom = int(y0 - quiet_px) + 2, int(y1 + quiet_px) - 1
            left, right = int(x0 - quiet_px) + 2, int(x1 + quiet_px) - 1
            ring[top:bottom, left:right] = True
            ring[int(y0) - 2 : int(y1) + 3, int(x0) - 2 : int(x1) + 3] = False
            assert image[ring].min() > 200
    text = subprocess.run(["pdftotext", str(pdf), "-"], capture_output=True, text=True).stdout
    for marker_id in expected:
        assert f"{dictionary} id {marker_id} {size_mm:g} mm" in " ".join(text.split())
    pngs = sorted(tmp_path.glob(f"{dictionary}_*.png"))
    assert len(pngs) == len(expected)
    png = cv2.imread(str(pngs[0]), cv2.IMREAD_GRAYSCALE)
    (png_corners,) = _markers(png, dictionary).values()
    from PIL import Image

    with Image.open(pngs[0]) as image:
        dpi_x, dpi_y = image.info["dpi"]
    assert abs(dpi_x - dpi_y) < 1e-6
    # Printed at its stored DPI, the PNG's marker has the requested size too.
    assert abs(_side_mm(png_corners) / MM_PER_PX / dpi_x * 25.4 - size_mm) < 0.5


def test_seed001_markers_match_its_generator_pixel_for_pixel(tmp_path: Path) -> None:
    """`DICT_3X3_32` PNGs are seed 001's images: extendDictionary(32, 3) with OpenCV's default
    seed drawn by OpenCV's marker image function, inside our white quiet zone."""
    args = ["calibrate", "markers", "--dictionary", "DICT_3X3_32", "--ids", "0-31"]
    assert main([*args, "--size-mm", "50", "--out", str(tmp_path)]) == 0
    seed_book = cv2.aruco.extendDictionary(32, 3)  # the seed's call, no seed argument
    for marker_id in range(32):
        png = cv2.imread(str(tmp_path / f"DICT_3X3_32_{marker_id}.png"), cv2.IMREAD_GRAYSCALE)
        dark = np.argwhere(png < 128)
        (top, left), (bottom, right) = dark.min(axis=0), dark.max(axis=0) + 1
        side = bottom - top
        assert right - left == side
        seed_image = cv2.aruco.generateImageMarker(seed_book, marker_id, int(side))
        np.testing.assert_array_equal(png[top:bottom, left:right], seed_image)
        quiet = png.copy()
        quiet[top:bottom, left:right] = 255
        assert quiet.min() == 255  # nothing but white around the marker


def test_chessboard_pdf_square_size(tmp_path: Path) -> None:
    """The seeds' 7x4 inner-corner 50 mm board on A3: squares measure 50 mm within 0.5 mm."""
    assert (
        main(["calibrate", "board", "chessboard:7x4:50mm", "--page", "A3", "--out", str(tmp_path)])
        == 0
    )
    (image,) = _render(next(tmp_path.glob("*.pdf")), dpi=100)
    assert _dashed_rows(image) >= 2
    found, corners = cv2.findChessboardCorners(image, (7, 4))
    assert found
    grid = corners.reshape(4, 7, 2) * 25.4 / 100
    span_x = np.linalg.norm(grid[:, -1] - grid[:, 0], axis=1) / 6
    span_y = np.linalg.norm(grid[-1] - grid[0], axis=1) / 3
    assert np.abs(np.concatenate([span_x, span_y]) - 50.0).max() < 0.5


def test_charuco_pdf_detects_every_corner(tmp_path: Path) -> None:
    """The tutorial ChArUco board on A3: all 24 corners found, squares 40 mm within 0.5 mm."""
    spec = parse_board("charuco:5x7:40mm:20mm:DICT_6X6_250")
    assert (
        main(["calibrate", "board", spec.describe(), "--page", "A3", "--out", str(tmp_path)]) == 0
    )
    (image,) = _render(next(tmp_path.glob("*.pdf")))
    board = spec.cv_board()
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(image)
    assert ids is not None and len(ids) == 24
    object_points, image_points = board.matchImagePoints(corners, ids)
    obj = object_points.reshape(-1, 3)[:, :2] * 1000
    img = image_points.reshape(-1, 2) * MM_PER_PX
    i, j = np.triu_indices(len(obj), 1)
    paper = np.linalg.norm(img[i] - img[j], axis=1)
    truth = np.linalg.norm(obj[i] - obj[j], axis=1)
    assert np.abs(paper - truth).max() < 0.5


@pytest.mark.slow
def test_board_pdf_round_trip_calibration(tmp_path: Path) -> None:
    """Board PDF -> render -> 15 synthetic views through a known camera -> within 1 %."""
    spec = "chessboard:9x6:20mm"
    assert main(["calibrate", "board", spec, "--out", str(tmp_path)]) == 0
    (page,) = _render(next(tmp_path.glob("*.pdf")), dpi=200)
    camera = PinholeCamera(
        np.array([[1000.0, 0, 630], [0, 1000.0, 370], [0, 0, 1]]),
        np.array([-0.15, 0.03, 0.0, 0.0, 0.0]),
        (1280, 720),
    )
    views = tmp_path / "views"
    write_views(views, Texture(page, 0.0254 / 200), camera, 15, seed=11)
    assert main(["calibrate", "run", str(views), "--board", spec, "--no-progress"]) == 0
    matrix, _dist, _size, rms = load_calibration(views / "calibration.yaml")
    truth = camera.camera_matrix
    assert abs(matrix[0, 0] / truth[0, 0] - 1) < 0.01
    assert abs(matrix[1, 1] / truth[1, 1] - 1) < 0.01
    assert abs(matrix[0, 2] / truth[0, 2] - 1) < 0.01
    assert abs(matrix[1, 2] / truth[1, 2] - 1) < 0.01
    assert rms < 0.5


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["markers", "--dictionary", "DICT_4X4_50", "--ids", "48-51", "--size-mm", "50"],
            "id 50 is outside DICT_4X4_50 (ids 0..49)",
        ),
        (
            ["markers", "--dictionary", "ARENA_3X3_32", "--ids", "32", "--size-mm", "50"],
            "id 32 is outside ARENA_3X3_32",
        ),
        (
            ["markers", "--dictionary", "DICT_9X9", "--ids", "1", "--size-mm", "50"],
            "'DICT_9X9' is not a marker dictionary",
        ),
        (["markers", "--ids", "1", "--size-mm", "250"], "does not fit A4"),
        (["markers", "--ids", "3-1", "--size-mm", "50"], "runs backwards"),
        (["markers", "--ids", "1", "--size-mm", "50", "--page", "B5"], "unknown page"),
        (["markers", "--ids", "1", "--size-mm", "0"], "--size-mm must be positive"),
        (["board", "chessboard:7x4:50mm"], "does not fit A4"),
        (["board", "chessboard:7x4"], "expected chessboard:COLSxROWS:SQUARE"),
        (["board", "charuco:5x7:40mm:21mm:DICT_6X6_250", "--page", "A3"], "whole marker modules"),
        (["board", "charuco:5x7:40mm:20mm:DICT_4X5_10"], "is not a marker dictionary"),
        (
            ["board", "charuco:5x7:40mm:20mm:DICT_4X4_10"],
            "needs 17 markers but DICT_4X4_10 has only",
        ),
        (
            ["markers", "--dictionary", "DICT_9X9_10", "--ids", "1", "--size-mm", "50"],
            "markers of 9x9 bits are outside 3..8",
        ),
    ],
)
def test_bad_printables_exit_2_without_files(tmp_path: Path, capsys, argv, message) -> None:
    """Each bad request: exit 2, one clear message, no file written."""
    assert main(["calibrate", *argv, "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
