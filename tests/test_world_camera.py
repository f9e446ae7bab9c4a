"""Camera intrinsics files: YAML and seed .npz loading, saving, rescaling, and clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from arena.config.calibration import CalibrationError
from arena.vision.camera_model import CameraModel, FrameSizeError

MODEL = CameraModel(
    np.array([[1400.0, 0, 965.5], [0, 1401.0, 539.5], [0, 0, 1]]),
    np.array([-0.06, 0.015, 0.0004, -0.0003, 0.0]),
    1920,
    1080,
)


def test_yaml_round_trip(tmp_path: Path) -> None:
    """save() writes the FileStorage YAML that load() (and OpenCV tools) read back."""
    path = tmp_path / "top" / "calibration.yaml"
    MODEL.save(path)
    text = path.read_text()
    assert "camera_matrix" in text and "distortion_coefficients" in text
    back = CameraModel.load(path)
    np.testing.assert_allclose(back.matrix, MODEL.matrix)
    np.testing.assert_allclose(back.dist, MODEL.dist)
    assert (back.width, back.height) == (1920, 1080)


def test_seed_npz_is_read(tmp_path: Path) -> None:
    """The seeds' calibration.npz (mtx, dist, no size) loads; the first frame gives the size."""
    path = tmp_path / "calibration.npz"
    np.savez(path, mtx=MODEL.matrix, dist=MODEL.dist.reshape(1, -1))
    model = CameraModel.load(path)
    np.testing.assert_allclose(model.matrix, MODEL.matrix)
    assert (model.width, model.height) == (None, None)
    assert model.for_size(1920, 1080).size == (1920, 1080)


def test_for_size_scales_when_the_aspect_matches() -> None:
    """Half size: focal lengths halve, the principal point follows pixel centres."""
    half = MODEL.for_size(960, 540)
    assert half.matrix[0, 0] == pytest.approx(700.0)
    assert half.matrix[0, 2] == pytest.approx((965.5 + 0.5) / 2 - 0.5)
    np.testing.assert_allclose(half.dist, MODEL.dist)
    assert MODEL.for_size(1920, 1080) is MODEL


def test_for_size_refuses_another_aspect_ratio() -> None:
    """A 4:3 frame from a 16:9 calibration: an error naming both sizes."""
    with pytest.raises(FrameSizeError, match=r"640x480.*1920x1080"):
        MODEL.for_size(640, 480)


@pytest.mark.parametrize(
    ("name", "content", "match"),
    [
        ("missing.yaml", None, "does not exist"),
        ("empty.yaml", "%YAML:1.0\n", "camera_matrix"),
        ("garbage.yaml", "\x00\x01 not yaml at all {{{", "FileStorage|camera_matrix"),
        (
            "nodist.yaml",
            "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n"
            "  dt: d\n  data: [1000., 0., 320., 0., 1000., 240., 0., 0., 1.]\n",
            "distortion_coefficients",
        ),
        (
            "badfocal.yaml",
            "%YAML:1.0\nimage_width: 640\nimage_height: 480\n"
            "camera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n"
            "  data: [-5., 0., 320., 0., 1000., 240., 0., 0., 1.]\n"
            "distortion_coefficients: !!opencv-matrix\n  rows: 1\n  cols: 5\n  dt: d\n"
            "  data: [0., 0., 0., 0., 0.]\n",
            "positive",
        ),
        ("broken.npz", "PK not really a zip", "npz"),
    ],
)
def test_unreadable_calibrations_raise_clear_errors(
    tmp_path: Path, name: str, content: str | None, match: str
) -> None:
    """Every bad file gives CalibrationError naming the file and the problem."""
    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    with pytest.raises(CalibrationError, match=match) as err:
        CameraModel.load(path)
    assert name in str(err.value)


def test_npz_without_mtx(tmp_path: Path) -> None:
    """An .npz lacking the camera matrix says which array is missing."""
    path = tmp_path / "c.npz"
    np.savez(path, dist=np.zeros(5))
    with pytest.raises(CalibrationError, match="'mtx'"):
        CameraModel.load(path)
