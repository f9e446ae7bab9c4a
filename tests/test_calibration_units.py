"""Pure pieces of the calibration toolkit: specs, selection, coverage, outliers, layout, files."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from arena.model.dictionaries import dictionary_names
from arena_calibration.boards import BoardSpecError, CharucoSpec, ChessboardSpec, parse_board
from arena_calibration.capture import sharpness
from arena_calibration.coverage import coverage_grid, coverage_map, coverage_share
from arena_calibration.io import CalibrationError, load_calibration
from arena_calibration.pages import PrintError, pack_grid, page, tile_positions
from arena_calibration.printables import marker_cells, parse_ids
from arena_calibration.select import select_diverse, view_features
from arena_calibration.solve import outlier_views


def test_parse_chessboard_and_charuco() -> None:
    """Both spec kinds parse, with units, and describe themselves canonically."""
    board = parse_board("chessboard:9x6:25mm")
    assert board == ChessboardSpec(9, 6, 0.025)
    assert board.describe() == "chessboard:9x6:25mm"
    assert parse_board("chessboard:7x4:5cm").square_m == pytest.approx(0.05)
    charuco = parse_board("charuco:5x7:40mm:20mm:DICT_6X6_250")
    assert charuco == CharucoSpec(5, 7, 0.04, 0.02, "DICT_6X6_250")
    assert charuco.corner_count == 24
    assert parse_board("charuco:6x8:30mm:22mm:DICT_4X4_50:legacy").legacy
    assert parse_board(charuco.describe()) == charuco


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("chessboard:9x6", "expected chessboard:COLSxROWS:SQUARE"),
        ("chessboard:9x6:25", "is not a length"),
        ("chessboard:1x6:25mm", "at least 2"),
        ("chessboard:9x6:0mm", "must be positive"),
        ("circles:4x11:20mm", "kind must be chessboard or charuco"),
        ("charuco:5x7:40mm:40mm:DICT_6X6_250", "smaller than the square"),
        ("charuco:5x7:40mm:20mm:DICT_NOPE", "is not a marker dictionary"),
        ("charuco:20x20:40mm:20mm:DICT_4X4_50", "needs 200 markers"),
    ],
)
def test_bad_board_specs(text: str, message: str) -> None:
    """Every malformed spec names the problem."""
    with pytest.raises(BoardSpecError, match=message):
        parse_board(text)


def test_object_points_follow_opencv_order() -> None:
    """`x` runs along the row of `cols` corners; spacing is the square size."""
    points = ChessboardSpec(4, 3, 0.02).object_points()
    assert points.shape == (12, 3)
    np.testing.assert_allclose(points[1], (0.02, 0, 0))
    np.testing.assert_allclose(points[4], (0, 0.02, 0))


def _projected(center_x: float, tilt_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """A 9x6 board at a given image position and tilt about its y axis, 640x480 camera."""
    spec = ChessboardSpec(9, 6, 0.025)
    obj = spec.object_points()
    rvec = np.array([0.0, np.radians(tilt_deg), 0.0])
    tvec = np.array([center_x - 0.1, -0.0625, 0.5])
    matrix = np.array([[600.0, 0, 320], [0, 600, 240], [0, 0, 1]])
    image, _ = cv2.projectPoints(obj, rvec, tvec, matrix, None)
    return image.reshape(-1, 2), obj


def test_view_features_see_position_and_tilt() -> None:
    """Moving the board right raises centre x; tilting it changes the tilt feature's sign."""
    left = view_features(*_projected(-0.1, 0), (640, 480))
    right = view_features(*_projected(0.1, 0), (640, 480))
    assert right[0] > left[0] + 0.1
    tilted_a = view_features(*_projected(0, 30), (640, 480))
    tilted_b = view_features(*_projected(0, -30), (640, 480))
    assert abs(left[4]) < 0.02
    assert tilted_a[4] * tilted_b[4] < 0 and abs(tilted_a[4]) > 0.1


def test_select_diverse_prefers_spread() -> None:
    """From a tight cluster plus far views, the far ones are chosen."""
    rng = np.random.default_rng(0)
    cluster = rng.normal(0, 0.01, (20, 5))
    far = np.array([[1, 0, 0, 0, 0], [-1, 0, 0, 0, 0], [0, 1, 0, 0, 0], [0, 0, 0, 1, 1.0]])
    chosen = select_diverse(np.vstack([cluster, far]), 5)
    assert len(chosen) == 5 and set(range(20, 24)) <= set(chosen)
    assert select_diverse(far, 10) == [0, 1, 2, 3]


def test_outlier_views_need_both_factor_and_floor() -> None:
    """Only errors above 3x the median and above the floor count as outliers."""
    errors = np.array([0.2, 0.25, 0.22, 1.5, 0.5])
    assert outlier_views(errors, 3.0, 1.0).tolist() == [3]
    assert outlier_views(np.array([0.1, 0.1, 0.5]), 3.0, 1.0).tolist() == []


def test_coverage_grid_marks_board_region() -> None:
    """A board in the top-left quarter covers only top-left cells."""
    points = np.array([[10, 10], [300, 10], [300, 220], [10, 220]], np.float32)
    grid = coverage_grid([points], (640, 480), (8, 6))
    assert grid[:2, :3].all() and not grid[3:, :].any() and not grid[:, 4:].any()
    assert coverage_map(grid).splitlines()[0] == "####...."
    assert coverage_share(grid) == pytest.approx(12 / 48)


def test_sharpness_drops_with_blur() -> None:
    """Variance of the Laplacian falls when an image is blurred."""
    image = np.kron(np.indices((8, 8)).sum(0) % 2 * 255, np.ones((30, 30))).astype(np.uint8)
    assert sharpness(cv2.GaussianBlur(image, (0, 0), 4)) < 0.1 * sharpness(image)


def test_parse_ids() -> None:
    """Ranges and lists, sorted and de-duplicated; junk refused."""
    assert parse_ids("10-13") == [10, 11, 12, 13]
    assert parse_ids("7, 1,4,7-9") == [1, 4, 7, 8, 9]
    with pytest.raises(PrintError, match="not an id"):
        parse_ids("a-b")


def test_every_dictionary_prints() -> None:
    """Every predefined dictionary and ARENA_3X3_32 yields a bordered marker pattern."""
    for name in dictionary_names():
        cells = marker_cells(name, 0)
        assert cells[0].all() and cells[-1].all() and cells[:, 0].all() and cells[:, -1].all()
        assert not cells[1:-1, 1:-1].all()


def test_pack_grid_and_positions() -> None:
    """40 mm tiles pack 4 x 6 on portrait A4 printable area; positions flow row by row."""
    grid = pack_grid(page("a4"), 45.0, 45.0)
    assert grid.per_page == 24
    spots = list(tile_positions(grid, 26, 45.0, 45.0))
    assert spots[1][1] - spots[0][1] == 45.0 and spots[24][0] == 1
    with pytest.raises(PrintError, match="does not fit A4"):
        pack_grid(page("A4"), 300.0, 300.0)
    assert page("letter").width_mm == pytest.approx(215.9)


def test_load_calibration_rejects_bad_files(tmp_path: Path) -> None:
    """Missing, non-YAML, missing keys, non-finite and wrong-shape matrices are refused."""
    with pytest.raises(CalibrationError, match="does not exist"):
        load_calibration(tmp_path / "missing.yaml")
    garbage = tmp_path / "garbage.yaml"
    garbage.write_text("this: [is: not opencv")
    with pytest.raises(CalibrationError):
        load_calibration(garbage)
    empty = tmp_path / "empty.yaml"
    empty.write_text("%YAML:1.0\n---\nimage_width: 640\n")
    with pytest.raises(CalibrationError, match="no camera_matrix"):
        load_calibration(empty)
    for matrix in (np.eye(2), np.array([[np.nan, 0, 1], [0, 1, 1], [0, 0, 1]])):
        path = tmp_path / "bad.yaml"
        storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        storage.write("camera_matrix", matrix)
        storage.release()
        with pytest.raises(CalibrationError, match="camera_matrix"):
            load_calibration(path)
    npz = tmp_path / "calibration.npz"
    np.savez(npz, mtx=np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]), dist=np.zeros(7))
    with pytest.raises(CalibrationError, match="has dist that are not 4, 5, 8"):
        load_calibration(npz)
    (tmp_path / "broken.npz").write_bytes(b"PK not a zip")
    with pytest.raises(CalibrationError, match="not a readable"):
        load_calibration(tmp_path / "broken.npz")


def test_load_seed_npz(tmp_path: Path) -> None:
    """The seeds' calibration.npz (mtx, dist only) loads without size or RMS."""
    matrix = np.array([[500.0, 0, 320], [0, 510, 240], [0, 0, 1]])
    np.savez(tmp_path / "calibration.npz", mtx=matrix, dist=np.array([[0.1, -0.2, 0, 0, 0.05]]))
    got, dist, size, rms = load_calibration(tmp_path / "calibration.npz")
    np.testing.assert_allclose(got, matrix)
    assert dist.shape == (5,) and size is None and rms is None
