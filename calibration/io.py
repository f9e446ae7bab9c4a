"""Calibration files: write YAML + npz atomically, load either format back."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import cv2
import numpy as np

from calibration.solve import Calibration

YAML_NAME = "calibration.yaml"
NPZ_NAME = "calibration.npz"
_DIST_LENGTHS = (4, 5, 8, 12, 14)


class CalibrationFileError(ValueError):
    """A calibration file that is missing, unparseable or holds impossible values."""


def atomic_write(path: Path, write) -> None:
    """Call `write(temp_path)` then rename onto `path`, so readers never see a partial file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, temp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        write(Path(temp))
        os.replace(temp, path)
    except BaseException:
        Path(temp).unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write bytes to `path` through a temporary name."""
    atomic_write(path, lambda temp: temp.write_bytes(data))


def _write_yaml(temp: Path, calibration: Calibration, board: str) -> None:
    """Write the FileStorage YAML (DESIGN.md format) to `temp`."""
    storage = cv2.FileStorage(str(temp), cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_FORMAT_YAML)
    try:
        width, height = calibration.image_size
        storage.write("image_width", width)
        storage.write("image_height", height)
        storage.write("board", board)
        storage.write("flags", calibration.flags)
        storage.write("camera_matrix", calibration.camera_matrix)
        storage.write("distortion_coefficients", calibration.dist.reshape(1, -1))
        storage.write("rms", calibration.rms)
        storage.write("nframes", len(calibration.view_names))
        storage.write("per_view_errors", calibration.per_view_errors.reshape(-1, 1))
        storage.write("extrinsic_parameters", np.hstack([calibration.rvecs, calibration.tvecs]))
        storage.write("views", "\n".join(calibration.view_names))
        storage.write("dropped_views", "\n".join(f"{n} {e:.3f}" for n, e in calibration.dropped))
    finally:
        storage.release()


def write_calibration(out_dir: Path, calibration: Calibration, board: str) -> tuple[Path, Path]:
    """Write calibration.yaml and calibration.npz into `out_dir`; return both paths."""
    yaml_path, npz_path = out_dir / YAML_NAME, out_dir / NPZ_NAME
    atomic_write(yaml_path, lambda temp: _write_yaml(temp, calibration, board))

    def write_npz(temp: Path) -> None:
        """np.savez into an open file, so it does not append its own suffix."""
        with temp.open("wb") as handle:
            np.savez(
                handle,
                mtx=calibration.camera_matrix,
                dist=calibration.dist.reshape(1, -1),
                image_size=np.array(calibration.image_size),
                rms=np.array(calibration.rms),
            )

    atomic_write(npz_path, write_npz)
    return yaml_path, npz_path


def _checked(path: Path, matrix, dist) -> tuple[np.ndarray, np.ndarray]:
    """Validate a camera matrix and distortion vector read from `path`."""
    matrix = np.asarray(matrix, np.float64) if matrix is not None else None
    if matrix is None or matrix.shape != (3, 3) or not np.isfinite(matrix).all():
        raise CalibrationFileError(f"{path}: camera_matrix must be a finite 3x3 matrix")
    if matrix[0, 0] <= 0 or matrix[1, 1] <= 0 or not np.allclose(matrix[2], (0, 0, 1)):
        raise CalibrationFileError(f"{path}: camera_matrix needs fx, fy > 0 and last row 0 0 1")
    dist = np.zeros(5) if dist is None else np.asarray(dist, np.float64).ravel()
    if dist.size not in _DIST_LENGTHS or not np.isfinite(dist).all():
        raise CalibrationFileError(
            f"{path}: distortion_coefficients must be 4, 5, 8, 12 or 14 finite numbers"
        )
    return matrix, dist


def _load_npz(path: Path):
    """(matrix, dist, size, rms) from the seeds' calibration.npz."""
    try:
        with np.load(path, allow_pickle=False) as data:
            if "mtx" not in data:
                raise CalibrationFileError(f"{path}: no 'mtx' array")
            matrix, dist = _checked(path, data["mtx"], data.get("dist"))
            size = tuple(int(v) for v in data["image_size"]) if "image_size" in data else None
            rms = float(data["rms"]) if "rms" in data else None
    except (OSError, ValueError, EOFError) as err:
        if isinstance(err, CalibrationFileError):
            raise
        raise CalibrationFileError(f"{path}: not a readable .npz ({err})") from None
    return matrix, dist, size, rms


def _load_storage(path: Path):
    """(matrix, dist, size, rms) from an OpenCV FileStorage YAML/XML file."""
    try:
        storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as err:
        # OpenCV's parser errors surface as cv2.error or, from the constructor, SystemError.
        reason = str(getattr(err, "msg", err)).strip().splitlines()[0]
        raise CalibrationFileError(f"{path}: not an OpenCV YAML/XML file ({reason})") from None
    try:
        if not storage.isOpened():
            raise CalibrationFileError(f"{path}: cannot be opened")
        matrix, dist = storage.getNode("camera_matrix"), storage.getNode("distortion_coefficients")
        if matrix.empty():
            raise CalibrationFileError(f"{path}: no camera_matrix")
        matrix, dist = _checked(path, matrix.mat(), None if dist.empty() else dist.mat())
        width, height = storage.getNode("image_width"), storage.getNode("image_height")
        size = None
        if not width.empty() and not height.empty():
            size = (int(width.real()), int(height.real()))
            if size[0] <= 0 or size[1] <= 0:
                raise CalibrationFileError(f"{path}: image_width/image_height must be positive")
        rms_node = storage.getNode("rms")
        if rms_node.empty():
            rms_node = storage.getNode("avg_reprojection_error")
        rms = None if rms_node.empty() else float(rms_node.real())
    except (cv2.error, SystemError) as err:
        raise CalibrationFileError(f"{path}: unreadable calibration values ({err})") from None
    finally:
        storage.release()
    return matrix, dist, size, rms


def load_calibration(
    path: str | Path,
) -> tuple[np.ndarray, np.ndarray, tuple[int, int] | None, float | None]:
    """(camera_matrix 3x3, dist, (width, height) or None, rms or None) from .yaml/.yml/.xml/.npz."""
    path = Path(path)
    if not path.is_file():
        raise CalibrationFileError(f"{path}: no such file")
    if path.suffix.lower() == ".npz":
        return _load_npz(path)
    return _load_storage(path)
