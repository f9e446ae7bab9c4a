"""The one reader of camera calibration files: OpenCV FileStorage YAML/XML or the seeds' .npz.

`arena.toml` checks its `calibration =` files with it, the cameras build their model from it and
the calibration tools read their own output back with it, so all three accept the same files.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

DIST_LENGTHS = (4, 5, 8, 12, 14)  # the distortion models OpenCV knows

# Sizes the seeds' cameras used; a file without a size is matched to the nearest of them.
_COMMON_SIZES = (
    (640, 480),
    (800, 600),
    (1024, 768),
    (1280, 720),
    (1280, 960),
    (1920, 1080),
    (2560, 1440),
    (3840, 2160),
)


class CalibrationError(ValueError):
    """A calibration that is missing, unreadable or holds impossible values (from a file or, in
    `CameraModel`, from code)."""


@dataclass(frozen=True)
class CalibrationFile:
    """What a calibration file holds, checked: intrinsics, distortion, and size and RMS if stored."""

    path: Path
    matrix: np.ndarray  # 3x3, finite, fx and fy > 0, last row 0 0 1
    dist: np.ndarray  # flat, 4, 5, 8, 12 or 14 finite values
    size: tuple[int, int] | None  # (width, height) as stored
    rms: float | None

    @property
    def image_size(self) -> tuple[int, int]:
        """The stored size, or for a file without one (the seeds' .npz, OpenCV's tutorial
        files) the common size whose centre is nearest the principal point."""
        if self.size is not None:
            return self.size
        cx: float = self.matrix[0, 2] + 0.5
        cy: float = self.matrix[1, 2] + 0.5

        def off_centre(size: tuple[int, int]) -> float:
            """How far the principal point is from the centre of `size`, relative to it."""
            return abs(size[0] / 2 - cx) / size[0] + abs(size[1] / 2 - cy) / size[1]

        best = min(_COMMON_SIZES, key=off_centre)
        if abs(best[0] / 2 - cx) / best[0] < 0.1 and abs(best[1] / 2 - cy) / best[1] < 0.1:
            return best
        return round(cx * 2), round(cy * 2)


def read_calibration(path: str | Path) -> CalibrationFile:
    """Read and check a calibration; CalibrationError names the file and the problem."""
    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"calibration file {path} does not exist")
    if path.suffix.lower() == ".npz":
        return _read_npz(path)
    return _read_storage(path)


def _fail(path: Path, reason: str) -> CalibrationError:
    """The error for `path`, worded as the config and the tools show it."""
    return CalibrationError(f"calibration file {path} {reason}")


def _matrix(path: Path, raw: object) -> np.ndarray:
    """The camera matrix, or an error saying what is wrong with it."""
    if raw is None:
        raise _fail(path, "has no camera_matrix")
    matrix = np.asarray(raw, np.float64)
    if matrix.shape != (3, 3) or not np.isfinite(matrix).all():
        raise _fail(path, "has a camera_matrix that is not a finite 3x3 matrix")
    if matrix[0, 0] <= 0 or matrix[1, 1] <= 0 or not np.allclose(matrix[2], (0, 0, 1)):
        raise _fail(path, "has a camera_matrix without positive fx, fy and last row 0 0 1")
    return matrix


def _dist(path: Path, raw: object) -> np.ndarray:
    """The flat distortion vector, or an error saying what is wrong with it."""
    if raw is None:
        raise _fail(path, "has no distortion_coefficients")
    dist = np.asarray(raw, np.float64).ravel()
    if dist.size not in DIST_LENGTHS or not np.isfinite(dist).all():
        raise _fail(path, "has distortion_coefficients that are not 4, 5, 8, 12 or 14 numbers")
    return dist


def _size(path: Path, width: float, height: float) -> tuple[int, int]:
    """A stored image size, which must be positive."""
    if not (0 < width <= 100_000 and 0 < height <= 100_000):
        raise _fail(path, f"has an impossible image size {width:g}x{height:g}")
    return int(width), int(height)


def _read_npz(path: Path) -> CalibrationFile:
    """The seeds' calibration.npz (`mtx`, `dist`) or the tools' (plus `image_size`, `rms`)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            for name in ("mtx", "dist"):
                if name not in data.files:
                    raise _fail(path, f"has no {name!r} array")
            matrix, dist = _matrix(path, data["mtx"]), _dist(path, data["dist"])
            key = next((k for k in ("image_size", "size") if k in data.files), None)
            stored = data[key] if key is not None else None
            size = None
            if stored is not None:
                if np.asarray(stored).size != 2:
                    raise _fail(path, "has an image_size that is not (width, height)")
                size = _size(path, *(float(v) for v in np.asarray(stored).ravel()))
            rms = float(data["rms"]) if "rms" in data.files else None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        if isinstance(err, CalibrationError):
            raise
        raise _fail(path, f"is not a readable .npz archive ({err})") from None
    return CalibrationFile(path, matrix, dist, size, rms)


def _read_storage(path: Path) -> CalibrationFile:
    """OpenCV FileStorage YAML/XML: `camera_matrix`, `distortion_coefficients`, optionally
    `image_width`/`image_height` and `rms` (or OpenCV's `avg_reprojection_error`)."""
    try:
        storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError, UnicodeError):
        # OpenCV's bindings surface a parse error as SystemError wrapping cv2.error.
        raise _fail(path, "is not OpenCV FileStorage YAML") from None
    try:
        if not storage.isOpened():
            raise _fail(path, "is not OpenCV FileStorage YAML")
        nodes = {
            name: storage.getNode(name)
            for name in ("camera_matrix", "distortion_coefficients", "image_width", "image_height")
        }
        matrix = _matrix(path, nodes["camera_matrix"].mat())
        dist = _dist(path, nodes["distortion_coefficients"].mat())
        width, height = nodes["image_width"], nodes["image_height"]
        size = None
        if not width.empty() or not height.empty():
            if not all(n.isInt() or n.isReal() for n in (width, height)):
                raise _fail(path, "needs both image_width and image_height as numbers")
            size = _size(path, width.real(), height.real())
        rms_node = storage.getNode("rms")
        if rms_node.empty():
            rms_node = storage.getNode("avg_reprojection_error")
        rms = float(rms_node.real()) if rms_node.isInt() or rms_node.isReal() else None
    except (cv2.error, SystemError) as err:
        raise _fail(path, f"holds unreadable values ({err})") from None
    finally:
        storage.release()
    return CalibrationFile(path, matrix, dist, size, rms)
