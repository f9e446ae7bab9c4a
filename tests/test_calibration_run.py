"""`arena calibrate run` on synthetic views through a known camera, and every bad-input case."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from arena.__main__ import main
from arena_calibration.boards import parse_board
from arena_calibration.io import load_calibration
from arena_calibration.synthetic import PinholeCamera, chessboard_texture, write_views

SPEC = "chessboard:9x6:25mm"
CAMERA = PinholeCamera(
    np.array([[820.0, 0.0, 648.0], [0.0, 815.0, 355.0], [0.0, 0.0, 1.0]]),
    np.array([-0.22, 0.06, 0.0008, -0.0005, 0.0]),
    (1280, 720),
)


@pytest.fixture(scope="module")
def views(tmp_path_factory) -> Path:
    """15 synthetic 1280x720 views of the 9x6 board, blurred and noisy."""
    folder = tmp_path_factory.mktemp("views")
    write_views(folder, chessboard_texture(parse_board(SPEC), 40), CAMERA, 15, seed=7)
    return folder


def _run(folder: Path, *extra: str) -> int:
    """`arena calibrate run FOLDER --board SPEC ...` without a progress bar."""
    return main(["calibrate", "run", str(folder), "--board", SPEC, "--no-progress", *extra])


def _copy(views: Path, target: Path, count: int) -> Path:
    """A folder holding the first `count` views."""
    target.mkdir()
    for path in sorted(views.glob("*.jpg"))[:count]:
        shutil.copy(path, target / path.name)
    return target


def test_recovers_known_camera(views: Path, tmp_path: Path, capsys) -> None:
    """Intrinsics within 0.5 % and distortion close to the camera that rendered the views."""
    assert _run(views, "--out", str(tmp_path)) == 0
    out = capsys.readouterr().out
    assert "coverage" in out and "RMS" in out
    matrix, dist, size, rms = load_calibration(tmp_path / "calibration.yaml")
    assert size == CAMERA.size
    truth = CAMERA.camera_matrix
    for index in ((0, 0), (1, 1)):
        assert abs(matrix[index] - truth[index]) < 0.005 * truth[index]
    assert abs(matrix[0, 2] - truth[0, 2]) < 3 and abs(matrix[1, 2] - truth[1, 2]) < 3
    assert abs(dist[0] - CAMERA.dist[0]) < 0.02
    assert rms < 0.5


def test_many_views_selects_diverse_subset(views: Path, tmp_path: Path) -> None:
    """With more views than --max-views, exactly that many are used."""
    assert _run(views, "--out", str(tmp_path), "--max-views", "10") == 0
    storage = cv2.FileStorage(str(tmp_path / "calibration.yaml"), cv2.FILE_STORAGE_READ)
    assert int(storage.getNode("nframes").real()) == 10
    storage.release()


def test_outlier_view_is_dropped(views: Path, tmp_path: Path) -> None:
    """A view whose corners were shifted (a bad detection) is dropped and the fit recovers."""
    from arena_calibration.detect import detect_all
    from arena_calibration.solve import calibrate

    spec = parse_board(SPEC)
    detections = [r.detection for r in detect_all(sorted(views.glob("*.jpg")), spec, 1, False)]
    detections = [d for d in detections if d is not None]
    bad = detections[3]
    shifted = bad.image_points.copy()
    shifted[::2] += 4.0  # every other corner off by 4 px
    detections[3] = type(bad)(bad.name, shifted, bad.object_points)
    result = calibrate(detections, CAMERA.size, min_views=10)
    assert [name for name, _ in result.dropped] == [bad.name]
    assert bad.name not in result.view_names
    assert result.rms < 0.5


def test_mixed_sizes_refused_naming_odd_files(views: Path, tmp_path: Path, capsys) -> None:
    """A folder with one image of another size is refused; the odd file is named."""
    folder = _copy(views, tmp_path / "mixed", 12)
    small = cv2.resize(cv2.imread(str(folder / "000.jpg")), (640, 360))
    cv2.imwrite(str(folder / "odd.jpg"), small)
    assert _run(folder) == 1
    err = capsys.readouterr().err
    assert "mixed image sizes" in err and "odd.jpg (640x360)" in err
    assert not (folder / "calibration.yaml").exists()


def test_board_found_nowhere(tmp_path: Path, capsys) -> None:
    """Images without the board: a clear refusal, nothing written."""
    folder = tmp_path / "blank"
    folder.mkdir()
    rng = np.random.default_rng(0)
    for index in range(3):
        cv2.imwrite(str(folder / f"{index}.jpg"), rng.integers(0, 255, (240, 320), np.uint8))
    assert _run(folder) == 1
    assert "found in none of the 3 images" in capsys.readouterr().err
    assert not (folder / "calibration.yaml").exists()


def test_too_few_views_says_how_many(views: Path, tmp_path: Path, capsys) -> None:
    """6 usable views with the default minimum of 10: refused with the count."""
    folder = _copy(views, tmp_path / "few", 6)
    assert _run(folder) == 1
    err = capsys.readouterr().err
    assert "only 6 usable views" in err and "need at least 10" in err
    assert list(folder.glob("calibration.*")) == []


def test_min_views_lowers_the_floor(views: Path, tmp_path: Path) -> None:
    """--min-views 5 accepts the same 6 views."""
    folder = _copy(views, tmp_path / "few", 6)
    assert _run(folder, "--min-views", "5") == 0
    assert (folder / "calibration.yaml").is_file()


def test_unreadable_files_skipped_and_listed(views: Path, tmp_path: Path, capsys) -> None:
    """A corrupt JPEG and a text file named .png are skipped, listed, and the run succeeds."""
    folder = _copy(views, tmp_path / "junk", 12)
    (folder / "broken.jpg").write_bytes(b"\xff\xd8\xff\xe0 not really a jpeg")
    (folder / "notes.png").write_text("hello")
    assert _run(folder) == 0
    out = capsys.readouterr().out
    assert "unreadable, skipped" in out and "broken.jpg" in out and "notes.png" in out


def test_bad_board_spec_exit_2(views: Path, capsys) -> None:
    """A spec that does not parse: exit 2 with the reason."""
    assert main(["calibrate", "run", str(views), "--board", "chessboard:9by6:25mm"]) == 2
    assert "is not like 9x6" in capsys.readouterr().err


def test_failed_write_leaves_previous_calibration(views: Path, tmp_path: Path, monkeypatch) -> None:
    """An interrupted write keeps the old calibration.yaml intact and leaves no temp file."""
    import arena_calibration.io as cio

    assert _run(views, "--out", str(tmp_path)) == 0
    before = (tmp_path / "calibration.yaml").read_bytes()

    def interrupted(*_args, **_kwargs):
        """Simulate Ctrl-C in the middle of writing."""
        raise KeyboardInterrupt

    monkeypatch.setattr(cio, "_write_yaml", interrupted)
    with pytest.raises(KeyboardInterrupt):
        cio.write_calibration(tmp_path, object(), "x")  # type: ignore[arg-type]
    assert (tmp_path / "calibration.yaml").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "calibration.npz",
        "calibration.yaml",
        "preview_undistorted.jpg",
    ]


def test_rerun_in_place_ignores_its_own_preview(views: Path, tmp_path: Path) -> None:
    """Calibrating into the views folder twice does not take the preview for a view."""
    folder = _copy(views, tmp_path / "again", 12)
    assert _run(folder) == 0
    assert _run(folder) == 0
    storage = cv2.FileStorage(str(folder / "calibration.yaml"), cv2.FILE_STORAGE_READ)
    assert "preview" not in storage.getNode("views").string()
    storage.release()


def test_unwritable_output_is_a_clear_error(views: Path, tmp_path: Path, capsys) -> None:
    """--out pointing into a regular file: exit 1 with a message, no traceback."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert _run(views, "--out", str(blocker / "sub")) == 1
    assert "cannot write the calibration" in capsys.readouterr().err


def _corners(image: np.ndarray) -> np.ndarray:
    """Sub-pixel 9x6 chessboard corners of a grayscale image."""
    found, corners = cv2.findChessboardCorners(image, (9, 6))
    assert found
    cv2.cornerSubPix(image, corners, (5, 5), (-1, -1), (3, 30, 1e-4))
    return corners.reshape(-1, 2)


def test_preview_is_the_first_view_undistorted(views: Path, tmp_path: Path) -> None:
    """The preview shows the first used view's corners where the true camera maps them undistorted."""
    assert _run(views, "--out", str(tmp_path)) == 0
    storage = cv2.FileStorage(str(tmp_path / "calibration.yaml"), cv2.FILE_STORAGE_READ)
    first = storage.getNode("views").string().splitlines()[0]
    storage.release()
    original = _corners(cv2.imread(str(views / first), cv2.IMREAD_GRAYSCALE))
    preview = _corners(cv2.imread(str(tmp_path / "preview_undistorted.jpg"), cv2.IMREAD_GRAYSCALE))
    matrix = CAMERA.camera_matrix
    ideal = cv2.undistortPoints(original.reshape(-1, 1, 2), matrix, CAMERA.dist, P=matrix)
    ideal = ideal.reshape(-1, 2)
    assert np.linalg.norm(original - ideal, axis=1).max() > 3.0  # the view is visibly distorted
    assert np.linalg.norm(preview - ideal, axis=1).max() < 0.5


def test_progress_bar_and_parallel_order(views: Path, tmp_path: Path, capsys) -> None:
    """Without --no-progress a corner progress bar runs; parallel detection keeps input order."""
    from arena_calibration.detect import detect_all

    folder = _copy(views, tmp_path / "bar", 11)
    assert main(["calibrate", "run", str(folder), "--board", SPEC]) == 0
    err = capsys.readouterr().err
    assert "corners" in err and "11/11" in err
    paths = sorted(folder.glob("0*.jpg"))
    parallel = detect_all(paths, parse_board(SPEC), workers=3, progress=False)
    serial = detect_all(paths, parse_board(SPEC), workers=1, progress=False)
    assert [r.name for r in parallel] == [p.name for p in paths]
    assert sum(r.detection is not None for r in parallel) >= 10
    for a, b in zip(parallel, serial, strict=True):
        assert (a.detection is None) == (b.detection is None)
        if a.detection is not None:
            np.testing.assert_array_equal(a.detection.image_points, b.detection.image_points)
