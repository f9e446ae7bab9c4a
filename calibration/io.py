"""Calibration files: write YAML + npz atomically; read back with the server's one reader."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import cv2
import numpy as np

from arena.config.calibration import (
    CalibrationError,
    principal_point_problem,
    read_calibration,
    write_calibration_yaml,
)

from .solve import Calibration

YAML_NAME = "calibration.yaml"
NPZ_NAME = "calibration.npz"
__all__ = [
    "NPZ_NAME",
    "YAML_NAME",
    "CalibrationError",
    "atomic_write",
    "atomic_write_bytes",
    "convert_calibration",
    "load_calibration",
    "write_calibration",
]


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
    """Write the FileStorage YAML (the format arena.toml reads) to `temp`."""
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


def load_calibration(
    path: str | Path,
) -> tuple[np.ndarray, np.ndarray, tuple[int, int] | None, float | None]:
    """(camera_matrix 3x3, dist, (width, height) or None, rms or None): the server's reader."""
    calibration = read_calibration(path)
    return calibration.matrix, calibration.dist, calibration.size, calibration.rms


def convert_calibration(
    source: Path, out: Path, size: tuple[int, int] | None = None
) -> tuple[int, int]:
    """Write `source` (any file the server reads) to `out` in Arena's own YAML; `size` is the
    image size for a file that stores none. Returns the size written."""
    calibration = read_calibration(source)
    if calibration.size is not None:
        if size is not None and size != calibration.size:
            stored = f"{calibration.size[0]}x{calibration.size[1]}"
            raise CalibrationError(
                f"calibration file {source} stores its size {stored}, not {size[0]}x{size[1]}"
            )
        size = calibration.size
    if size is None:
        raise CalibrationError(
            f"calibration file {source} stores no image size: give --width and --height "
            "(the size of the images it was made from)"
        )
    problem = principal_point_problem(calibration.matrix, *size)
    if problem is not None:
        raise CalibrationError(f"calibration file {source} {problem}")
    matrix, dist, rms = calibration.matrix, calibration.dist, calibration.rms
    atomic_write(out, lambda temp: write_calibration_yaml(temp, matrix, dist, size, rms))
    return size
