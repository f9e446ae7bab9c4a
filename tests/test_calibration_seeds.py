"""The seeds' calibration files, made the way the seeds made them, read as they are; bad ones
refused with the file's name (at config load where it can be known, as a camera status otherwise);
`arena calibrate convert` to Arena's own YAML."""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from arena.__main__ import main
from arena.config import ConfigError, load_config
from arena.config.calibration import CalibrationError, read_calibration
from arena.vision.camera_model import CameraModel, FrameSizeError

# A 1920x1080 phone camera as the seeds calibrated it (calibrateCamera's output types).
MTX = np.array([[1402.7, 0.0, 963.1], [0.0, 1399.2, 541.8], [0.0, 0.0, 1.0]])
DIST = np.array([[0.081, -0.214, 0.0012, -0.0007, 0.113]])
SIZE = (1920, 1080)


def _seed000(folder: Path) -> Path:
    """Seed 000: np.savez of calibrateCamera's results."""
    rvecs = tuple(np.full((3, 1), 0.1 * k) for k in range(3))
    tvecs = tuple(np.full((3, 1), 1.0 + k) for k in range(3))
    path = folder / "calibration.npz"
    np.savez(path, ret=0.31, mtx=MTX, dist=DIST, rvecs=rvecs, tvecs=tvecs)
    return path


def _seed001(folder: Path) -> Path:
    """Seed 001: two np.save files side by side."""
    np.save(folder / "calibration_matrix.npy", MTX)
    np.save(folder / "distortion_coefficients.npy", DIST)
    return folder / "calibration_matrix.npy"


def _seed002(folder: Path, with_matrix: bool = True) -> Path:
    """Seed 002: picamera.yml through cv2.FileStorage (`matrix`, `new_matrix`, `distortion_coef`)."""
    new_mtx, _ = cv2.getOptimalNewCameraMatrix(MTX, DIST, SIZE, 1, SIZE)
    path = folder / "picamera.yml"
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    if with_matrix:
        storage.write("matrix", MTX)
    storage.write("new_matrix", new_mtx)
    storage.write("distortion_coef", DIST)
    storage.release()
    return path


@pytest.mark.parametrize("make", [_seed000, _seed001, _seed002])
def test_seed_files_are_read_as_they_are(tmp_path: Path, make) -> None:
    """Matrix and distortion come back exactly; no size is invented."""
    calibration = read_calibration(make(tmp_path))
    np.testing.assert_array_equal(calibration.matrix, MTX)
    np.testing.assert_array_equal(calibration.dist, DIST.ravel())
    assert calibration.size is None


def test_picamera_without_matrix_uses_new_matrix(tmp_path: Path) -> None:
    """A picamera.yml holding only `new_matrix` is read with it."""
    new_mtx, _ = cv2.getOptimalNewCameraMatrix(MTX, DIST, SIZE, 1, SIZE)
    calibration = read_calibration(_seed002(tmp_path, with_matrix=False))
    np.testing.assert_allclose(calibration.matrix, new_mtx)


def test_a_file_without_size_takes_the_first_frames_size(tmp_path: Path) -> None:
    """The model adopts the first frame's size, then scales to other sizes of that aspect."""
    model = CameraModel.load(_seed001(tmp_path))
    assert model.width is None
    sized = model.for_size(*SIZE)
    assert sized.size == SIZE
    np.testing.assert_array_equal(sized.matrix, MTX)
    assert sized.for_size(960, 540).matrix[0, 0] == pytest.approx(MTX[0, 0] / 2)


def test_a_file_for_another_size_is_a_frame_size_error_naming_it(tmp_path: Path) -> None:
    """A 640x480 calibration (principal point near 320, 240) on 1920x1080 frames cannot fit."""
    small = MTX.copy()
    small[:2, 2] = (319.5, 241.0)
    np.save(tmp_path / "calibration_matrix.npy", small)
    np.save(tmp_path / "distortion_coefficients.npy", DIST)
    model = CameraModel.load(tmp_path / "calibration_matrix.npy")
    with pytest.raises(
        FrameSizeError, match=re.escape("calibration_matrix.npy stores no image size")
    ):
        model.for_size(*SIZE)
    assert model.for_size(640, 480).size == (640, 480)


def test_the_camera_status_names_a_file_that_does_not_fit_the_frames(tmp_path: Path) -> None:
    """Never a crash: frames the calibration cannot be for give "wrong frame size" naming the
    file; a file that fits takes the first frame's size."""
    from arena.vision.processor import FrameProcessor

    small = MTX.copy()
    small[:2, 2] = (319.5, 241.0)
    np.save(tmp_path / "calibration_matrix.npy", small)
    np.save(tmp_path / "distortion_coefficients.npy", DIST)
    config = load_config(_config(tmp_path, "calibration_matrix.npy"))
    processor = FrameProcessor(config, config.cameras[0])
    frame = np.full((SIZE[1], SIZE[0]), 128, np.uint8)
    result = processor.process_image(frame, 0.0, 0)
    assert result.status == "wrong frame size" and not result.usable
    assert "calibration_matrix.npy stores no image size" in result.detail
    assert processor.process_image(frame[:480, :640], 0.1, 1).status == "waiting for floor markers"
    assert processor.camera_model.size == (640, 480)
    # From now on a 16:9 frame is another aspect ratio than the size the first frame gave.
    result = processor.process_image(frame, 0.2, 2)
    assert result.status == "wrong frame size" and "640x480" in result.detail


def _pickle_bomb(marker: Path) -> object:
    """An object whose unpickling would create `marker`."""

    class Bomb:
        def __reduce__(self):
            return (Path.touch, (marker,))

    return Bomb()


def test_pickles_are_never_loaded(tmp_path: Path) -> None:
    """Object arrays in .npy or .npz are refused without running their pickle."""
    marker = tmp_path / "pwned"
    bomb = np.array([_pickle_bomb(marker)], dtype=object)
    np.save(tmp_path / "calibration_matrix.npy", bomb, allow_pickle=True)
    np.save(tmp_path / "distortion_coefficients.npy", DIST)
    with pytest.raises(
        CalibrationError, match=re.escape("calibration_matrix.npy is not a readable .npy")
    ):
        read_calibration(tmp_path / "calibration_matrix.npy")
    np.savez(tmp_path / "calibration.npz", mtx=bomb, dist=DIST)
    with pytest.raises(CalibrationError, match=re.escape("calibration.npz is not a readable .npz")):
        read_calibration(tmp_path / "calibration.npz")
    assert not marker.exists()


@pytest.mark.parametrize(
    ("matrix", "dist", "reason"),
    [
        (np.eye(3)[:2], DIST, "not a finite 3x3 matrix"),
        (np.where(MTX == 1402.7, np.nan, MTX), DIST, "not a finite 3x3 matrix"),
        (MTX * -1, DIST, "without positive fx"),
        (np.array([[1400.0, 300.0, 960], [0, 1400, 540], [0, 0, 1]]), DIST, "not a camera matrix"),
        (np.array([[1400.0, 0, -960], [0, 1400, 540], [0, 0, 1]]), DIST, "not a camera matrix"),
        (MTX, np.zeros(3), "not 4, 5, 8, 12 or 14 finite numbers"),
        (MTX, np.full(5, np.inf), "not 4, 5, 8, 12 or 14 finite numbers"),
        (MTX, np.array(["a", "b", "c", "d"]), "that are not numbers"),
    ],
)
def test_impossible_npy_pairs_name_the_file(tmp_path: Path, matrix, dist, reason) -> None:
    """Wrong shapes, NaN, a matrix that is no camera's: CalibrationError naming the file."""
    np.save(tmp_path / "calibration_matrix.npy", matrix)
    np.save(tmp_path / "distortion_coefficients.npy", dist)
    with pytest.raises(CalibrationError, match=reason) as err:
        read_calibration(tmp_path / "calibration_matrix.npy")
    assert str(tmp_path) in str(err.value)


def test_a_lone_npy_and_an_oversized_file_are_refused(tmp_path: Path) -> None:
    """The matrix without its distortion beside it; a file too big to be a calibration."""
    np.save(tmp_path / "calibration_matrix.npy", MTX)
    with pytest.raises(
        CalibrationError, match=re.escape("needs its distortion_coefficients.npy beside it")
    ):
        read_calibration(tmp_path / "calibration_matrix.npy")
    np.save(tmp_path / "distortion_coefficients.npy", DIST)
    with pytest.raises(CalibrationError, match="holds the distortion only"):
        read_calibration(tmp_path / "distortion_coefficients.npy")
    big = tmp_path / "big.yaml"
    big.write_bytes(b"%YAML:1.0\n" + b"#" * (5 * 1024 * 1024))
    with pytest.raises(CalibrationError, match=r"big\.yaml is \d+ bytes, more than a calibration"):
        read_calibration(big)


def test_an_npz_member_too_big_is_refused_before_it_is_read(tmp_path: Path) -> None:
    """A compressed member that inflates past the limit is not decompressed."""
    path = tmp_path / "calibration.npz"
    np.savez_compressed(path, mtx=MTX, dist=np.zeros((1200, 1200)))
    assert path.stat().st_size < 100_000
    with pytest.raises(CalibrationError, match="has a 'dist' array of"):
        read_calibration(path)


def test_a_stored_size_that_does_not_fit_the_matrix_is_refused(tmp_path: Path) -> None:
    """A YAML claiming 640x480 for a matrix centred at (963, 542)."""
    path = tmp_path / "calibration.yaml"
    CameraModel(MTX, DIST, *SIZE).save(path)
    text = path.read_text().replace("image_width: 1920", "image_width: 640")
    path.write_text(text.replace("image_height: 1080", "image_height: 480"))
    with pytest.raises(CalibrationError, match="far from the centre of 640x480 images"):
        read_calibration(path)


def _config(tmp_path: Path, calibration: str, size: str = "") -> Path:
    """An arena.toml with one camera using `calibration`."""
    path = tmp_path / "arena.toml"
    path.write_text(
        f"[[cameras]]\nname = 'top'\nsource = '0'\ncalibration = '{calibration}'\n{size}"
    )
    return path


@pytest.mark.parametrize("make", [_seed000, _seed001, _seed002])
def test_arena_toml_takes_the_seed_files(tmp_path: Path, make) -> None:
    """`cameras.calibration` names the seed file as it is."""
    path = make(tmp_path)
    config = load_config(_config(tmp_path, path.name))
    assert config.cameras[0].calibration == path


def test_config_errors_name_the_key_and_the_file(tmp_path: Path) -> None:
    """Knowable at load: a missing distortion file, a size the camera is configured not to have."""
    np.save(tmp_path / "calibration_matrix.npy", MTX)
    with pytest.raises(ConfigError) as err:
        load_config(_config(tmp_path, "calibration_matrix.npy"))
    message = str(err.value)
    assert message.startswith("arena.toml: cameras[0].calibration: calibration file ")
    assert "calibration_matrix.npy needs its distortion_coefficients.npy" in message
    np.save(tmp_path / "distortion_coefficients.npy", DIST)
    with pytest.raises(ConfigError, match="stores no image size and has its principal point"):
        load_config(_config(tmp_path, "calibration_matrix.npy", "width = 640\nheight = 480\n"))
    CameraModel(MTX, DIST, *SIZE).save(tmp_path / "own.yaml")
    with pytest.raises(
        ConfigError, match=re.escape("own.yaml is for 1920x1080 images, not 640x480")
    ):
        load_config(_config(tmp_path, "own.yaml", "width = 640\nheight = 480\n"))
    assert load_config(_config(tmp_path, "own.yaml", "width = 1280\nheight = 720\n"))


@pytest.mark.parametrize("make", [_seed000, _seed001, _seed002])
def test_convert_writes_arenas_own_yaml(tmp_path: Path, make, capsys) -> None:
    """`arena calibrate convert IN OUT.yaml --width --height`: the same camera, with its size."""
    source = make(tmp_path)
    out = tmp_path / "out" / "calibration.yaml"
    argv = ["calibrate", "convert", str(source), str(out), "--width", "1920", "--height", "1080"]
    assert main(argv) == 0
    assert "1920x1080" in capsys.readouterr().out
    back = read_calibration(out)
    np.testing.assert_allclose(back.matrix, MTX)
    np.testing.assert_allclose(back.dist, DIST.ravel())
    assert back.size == SIZE
    storage = cv2.FileStorage(str(out), cv2.FILE_STORAGE_READ)  # what OpenCV's tools read
    np.testing.assert_allclose(storage.getNode("camera_matrix").mat(), MTX)
    storage.release()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ([], "stores no image size: give --width and --height"),
        (["--width", "640", "--height", "480"], "far from the centre of 640x480 images"),
        (["--width", "1920"], "give both --width and --height"),
        (["--width", "0", "--height", "1080"], "must be positive"),
    ],
)
def test_convert_refuses_what_cannot_be_right(tmp_path: Path, capsys, extra, message) -> None:
    """Exit 2, one line, nothing written."""
    source = _seed001(tmp_path)
    out = tmp_path / "out.yaml"
    assert main(["calibrate", "convert", str(source), str(out), *extra]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_convert_keeps_a_stored_size_and_refuses_another(tmp_path: Path, capsys) -> None:
    """A file with its size needs no --width/--height; a different one is an error."""
    source = tmp_path / "own.yaml"
    CameraModel(MTX, DIST, *SIZE).save(source)
    out = tmp_path / "copy.yaml"
    assert main(["calibrate", "convert", str(source), str(out)]) == 0
    assert read_calibration(out).size == SIZE
    argv = ["calibrate", "convert", str(source), str(out), "--width", "1280", "--height", "720"]
    assert main(argv) == 2
    assert "stores its size 1920x1080, not 1280x720" in capsys.readouterr().err
    bad = tmp_path / "broken.npz"
    bad.write_bytes(b"PK not a zip")
    assert main(["calibrate", "convert", str(bad), str(tmp_path / "x.yaml")]) == 2
    assert "broken.npz is not a readable .npz archive" in capsys.readouterr().err
