"""Calibration on real photos: OpenCV's chessboard set and the ChArUco tutorial set."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from arena.__main__ import main
from arena_calibration.boards import parse_board
from arena_calibration.io import load_calibration
from arena_calibration.run import RunOptions, RunReport, run_calibration
from arena_calibration.solve import board_pose

# left_intrinsics.yml (README section A) and the README's suggested tolerances.
LEFT_REFERENCE = {
    "fx": 535.91573396163199,
    "fy": 535.91573396163199,
    "cx": 342.28315473308373,
    "cy": 235.57082909788173,
}
# tutorial_camera_charuco.yml.
CHARUCO_REFERENCE = {
    "fx": 452.51072219637672,
    "fy": 456.76707935146891,
    "cx": 317.70297317353277,
    "cy": 277.75155919135995,
}


def _intrinsics(matrix: np.ndarray) -> dict[str, float]:
    """fx, fy, cx, cy of a camera matrix."""
    return {"fx": matrix[0, 0], "fy": matrix[1, 1], "cx": matrix[0, 2], "cy": matrix[1, 2]}


def _reference_rows(folder: Path) -> dict[str, dict[str, str]]:
    """Rows of left_extrinsics_reference.csv by image name."""
    with (folder / "left_extrinsics_reference.csv").open() as handle:
        return {row["image"]: row for row in csv.DictReader(handle)}


def _reference_poses(folder: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Board poses stored in left_intrinsics.yml, decoded in left_extrinsics_reference.csv."""
    return {
        name: (
            np.array([float(row[f"rvec_{a}"]) for a in "xyz"]),
            np.array([float(row[f"tvec_{a}_m"]) for a in "xyz"]),
        )
        for name, row in _reference_rows(folder).items()
    }


def _reprojection_px(view, matrix, dist, rvec, tvec) -> float:
    """RMS pixel distance between detected corners and the board projected at a pose."""
    projected, _ = cv2.projectPoints(view.object_points, rvec, tvec, matrix, dist)
    return float(np.sqrt(((projected.reshape(-1, 2) - view.image_points) ** 2).sum(1).mean()))


def _angle_deg(rvec_a: np.ndarray, rvec_b: np.ndarray) -> float:
    """Rotation angle between two Rodrigues rotations, degrees."""
    delta = cv2.Rodrigues(rvec_a)[0].T @ cv2.Rodrigues(rvec_b)[0]
    return float(np.degrees(np.linalg.norm(cv2.Rodrigues(delta)[0])))


@dataclass(frozen=True)
class Calibrated:
    """A calibration's report and the folder it wrote its files to."""

    report: RunReport
    out_dir: Path


@pytest.fixture(scope="module")
def left(test_data: Path, tmp_path_factory) -> Calibrated:
    """Calibrate the 13 left images once for the tests below."""
    out = tmp_path_factory.mktemp("left")
    spec = parse_board("chessboard:9x6:25mm")
    options = RunOptions(pattern="left*.jpg", progress=False)
    return Calibrated(run_calibration(test_data / "calib_chessboard", spec, out, options), out)


def test_chessboard_intrinsics_match_reference(left) -> None:
    """fx/fy within 0.5 %, cx/cy within 3 px, RMS below 0.5 px."""
    got = _intrinsics(left.report.calibration.camera_matrix)
    assert len(left.report.calibration.view_names) == 13
    for key in ("fx", "fy"):
        assert abs(got[key] - LEFT_REFERENCE[key]) <= 0.005 * LEFT_REFERENCE[key], (key, got)
    for key in ("cx", "cy"):
        assert abs(got[key] - LEFT_REFERENCE[key]) <= 3.0, (key, got)
    assert left.report.calibration.rms < 0.5


def test_chessboard_poses_match_reference(left, test_data: Path) -> None:
    """Our corners under the yml intrinsics give the stored poses within 1 mm and 0.1 deg.

    The exception is a view whose reference fit was itself poor (left02, 1.18 px): the sample's
    fixed 11 px cornerSubPix window spans neighbouring corners there. For such a view our
    corners must fit the reference camera far better, and the pose agree within 1.5 mm / 1 deg.
    """
    folder = test_data / "calib_chessboard"
    matrix, dist, size, _ = load_calibration(folder / "left_intrinsics.yml")
    assert size == (640, 480)
    reference = _reference_poses(folder)
    rows = _reference_rows(folder)
    assert {d.name for d in left.report.detections} == set(reference)
    for view in left.report.detections:
        rvec, tvec = board_pose(view, matrix, dist)
        ref_rvec, ref_tvec = reference[view.name]
        reference_error = float(rows[view.name]["per_view_reproj_err_px"])
        if reference_error < 1.0:
            assert np.linalg.norm(tvec - ref_tvec) < 1e-3, view.name
            assert _angle_deg(rvec, ref_rvec) < 0.1, view.name
        else:
            ours = _reprojection_px(view, matrix, dist, rvec, tvec)
            assert ours < 0.5 * reference_error, (view.name, ours)
            assert np.linalg.norm(tvec - ref_tvec) < 1.5e-3, view.name
            assert _angle_deg(rvec, ref_rvec) < 1.0, view.name


def test_calibration_extrinsics_close_to_reference(left, test_data: Path) -> None:
    """The poses our own calibration stores are within 1 % of range and 0.5 deg."""
    reference = _reference_poses(test_data / "calib_chessboard")
    cal = left.report.calibration
    for name, rvec, tvec in zip(cal.view_names, cal.rvecs, cal.tvecs, strict=True):
        ref_rvec, ref_tvec = reference[name]
        assert np.linalg.norm(tvec - ref_tvec) < 0.01 * np.linalg.norm(ref_tvec), name
        assert _angle_deg(rvec, ref_rvec) < 0.5, name


def test_written_files_load_back(left) -> None:
    """calibration.yaml and calibration.npz hold the same camera; YAML has size and RMS."""
    cal = left.report.calibration
    matrix, dist, size, rms = load_calibration(left.out_dir / "calibration.yaml")
    np.testing.assert_allclose(matrix, cal.camera_matrix)
    np.testing.assert_allclose(dist, cal.dist)
    assert size == (640, 480)
    assert rms == pytest.approx(cal.rms)
    npz_matrix, npz_dist, _, _ = load_calibration(left.out_dir / "calibration.npz")
    np.testing.assert_allclose(npz_matrix, cal.camera_matrix)
    np.testing.assert_allclose(npz_dist, cal.dist)
    storage = cv2.FileStorage(str(left.out_dir / "calibration.yaml"), cv2.FILE_STORAGE_READ)
    assert storage.getNode("board").string() == "chessboard:9x6:25mm"
    assert storage.getNode("per_view_errors").mat().shape == (13, 1)
    storage.release()
    preview = cv2.imread(str(left.out_dir / "preview_undistorted.jpg"))
    assert preview.shape == (480, 640, 3)
    # The server reads both files through arena.toml's `calibration =` (the format arena.toml reads).
    from arena.config import check_calibration_file
    from arena.vision.camera_model import CameraModel

    for name in ("calibration.yaml", "calibration.npz"):
        check_calibration_file("cameras[0]", left.out_dir / name)
        model = CameraModel.load(left.out_dir / name)
        np.testing.assert_allclose(model.matrix, cal.camera_matrix)
        np.testing.assert_allclose(model.dist, cal.dist)
        assert (model.width, model.height) == (640, 480)


def test_charuco_cli_matches_tutorial(test_data: Path, tmp_path: Path, capsys) -> None:
    """`arena calibrate run` on img_00..03 lands within 2 % / 3 px / 0.3 px of the tutorial."""
    code = main(
        [
            "calibrate",
            "run",
            str(test_data / "charuco"),
            "--pattern",
            "img_*.jpg",
            "--board",
            "charuco:5x7:40mm:20mm:DICT_6X6_250",
            "--min-views",
            "4",
            "--out",
            str(tmp_path),
            "--no-progress",
        ]
    )
    assert code == 0
    assert "RMS" in capsys.readouterr().out
    matrix, _dist, size, rms = load_calibration(tmp_path / "calibration.yaml")
    got = _intrinsics(matrix)
    assert size == (640, 480)
    for key in ("fx", "fy"):
        assert abs(got[key] - CHARUCO_REFERENCE[key]) <= 0.02 * CHARUCO_REFERENCE[key], got
    for key in ("cx", "cy"):
        assert abs(got[key] - CHARUCO_REFERENCE[key]) <= 3.0, got
    assert rms < 0.3


def test_loader_reads_opencv_sample_files(test_data: Path) -> None:
    """load_calibration reads OpenCV's own sample outputs (avg_reprojection_error as RMS)."""
    matrix, dist, size, rms = load_calibration(
        test_data / "charuco" / "tutorial_camera_charuco.yml"
    )
    assert _intrinsics(matrix)["fx"] == pytest.approx(CHARUCO_REFERENCE["fx"])
    assert dist.shape == (5,) and size == (640, 480)
    assert rms == pytest.approx(0.18234905535936044)
