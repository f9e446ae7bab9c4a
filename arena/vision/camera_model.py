"""Camera intrinsics: load/save OpenCV FileStorage YAML or the seeds' .npz, rescale per frame size."""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np


class CalibrationError(ValueError):
    """A calibration file is missing, unreadable or holds nonsense."""


class FrameSizeError(ValueError):
    """A frame's size does not fit the calibration (different aspect ratio)."""


@dataclass(frozen=True)
class CameraModel:
    """Pinhole intrinsics with OpenCV distortion coefficients for one image size."""

    matrix: np.ndarray
    dist: np.ndarray
    width: int
    height: int

    def __post_init__(self) -> None:
        """Normalize array shapes and reject impossible values."""
        matrix = np.asarray(self.matrix, dtype=np.float64)
        dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        if matrix.shape != (3, 3) or not np.all(np.isfinite(matrix)):
            raise CalibrationError(f"camera matrix must be a finite 3x3 matrix, got {matrix!r}")
        if matrix[0, 0] <= 0 or matrix[1, 1] <= 0:
            raise CalibrationError("camera matrix focal lengths must be positive")
        if dist.size not in (0, 4, 5, 8, 12, 14) or not np.all(np.isfinite(dist)):
            raise CalibrationError(f"distortion must have 4, 5, 8, 12 or 14 finite values: {dist}")
        if self.width <= 0 or self.height <= 0:
            raise CalibrationError(f"image size must be positive, got {self.width}x{self.height}")
        object.__setattr__(self, "matrix", matrix)
        object.__setattr__(self, "dist", dist if dist.size else np.zeros(5))

    @classmethod
    def load(cls, path: Path) -> CameraModel:
        """Read a FileStorage YAML (camera_matrix, distortion_coefficients, image_width/height)
        or a seeds' .npz (mtx, dist); raise CalibrationError naming the file otherwise."""
        path = Path(path)
        if not path.is_file():
            raise CalibrationError(f"{path}: calibration file not found")
        if path.suffix.lower() == ".npz":
            return _load_npz(path)
        return _load_yaml(path)

    def for_size(self, width: int, height: int) -> CameraModel:
        """These intrinsics for a frame of width x height (scaled when the aspect ratio matches)."""
        if (width, height) == (self.width, self.height):
            return self
        sx, sy = width / self.width, height / self.height
        if not math.isclose(sx, sy, rel_tol=0.01):
            raise FrameSizeError(
                f"frame size {width}x{height} does not match the calibration size "
                f"{self.width}x{self.height} (different aspect ratio)"
            )
        scale = np.array([[sx, 0.0, 0.0], [0.0, sy, 0.0], [0.0, 0.0, 1.0]])
        matrix = scale @ self.matrix
        # Pixel centres: pixel i covers [i, i+1), so the principal point scales about -0.5.
        matrix[0, 2] = (self.matrix[0, 2] + 0.5) * sx - 0.5
        matrix[1, 2] = (self.matrix[1, 2] + 0.5) * sy - 0.5
        return CameraModel(matrix, self.dist.copy(), width, height)

    def save(self, path: Path) -> None:
        """Write the OpenCV FileStorage YAML format that `load` reads."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_FORMAT_YAML)
        try:
            fs.write("image_width", int(self.width))
            fs.write("image_height", int(self.height))
            fs.write("camera_matrix", self.matrix)
            fs.write("distortion_coefficients", self.dist.reshape(1, -1))
        finally:
            fs.release()


def _load_yaml(path: Path) -> CameraModel:
    """Parse a FileStorage YAML calibration."""
    try:
        return _parse_yaml(path)
    except (cv2.error, SystemError, UnicodeError) as err:
        # OpenCV's parser reports broken YAML as cv2.error or a SystemError from the bindings.
        raise CalibrationError(f"{path}: not a readable OpenCV YAML file: {err}") from None


def _parse_yaml(path: Path) -> CameraModel:
    """Read the nodes of a FileStorage YAML calibration."""
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_FORMAT_YAML)
    try:
        if not fs.isOpened():
            raise CalibrationError(f"{path}: not a readable OpenCV YAML file")
        matrix = fs.getNode("camera_matrix").mat()
        dist = fs.getNode("distortion_coefficients").mat()
        width = fs.getNode("image_width")
        height = fs.getNode("image_height")
        if matrix is None:
            raise CalibrationError(f"{path}: no camera_matrix")
        if dist is None:
            raise CalibrationError(f"{path}: no distortion_coefficients")
        if width.empty() or height.empty() or not (width.isReal() or width.isInt()):
            raise CalibrationError(f"{path}: no image_width/image_height")
        try:
            return CameraModel(matrix, dist, int(width.real()), int(height.real()))
        except CalibrationError as err:
            raise CalibrationError(f"{path}: {err}") from None
    finally:
        fs.release()


# Sizes the seeds' cameras used; an .npz without a size is matched to the nearest of them.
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


def _guess_size(matrix: np.ndarray) -> tuple[int, int]:
    """The image size of a calibration that stored none: the common size whose centre is
    nearest the principal point (the seeds' phone cameras had it within a few % of centre)."""
    cx, cy = matrix[0, 2] + 0.5, matrix[1, 2] + 0.5
    best = min(_COMMON_SIZES, key=lambda s: abs(s[0] / 2 - cx) / s[0] + abs(s[1] / 2 - cy) / s[1])
    if abs(best[0] / 2 - cx) / best[0] < 0.1 and abs(best[1] / 2 - cy) / best[1] < 0.1:
        return best
    return round(cx * 2), round(cy * 2)


def _load_npz(path: Path) -> CameraModel:
    """Parse a seeds' calibration.npz; the image size is taken as twice the principal point."""
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in ("mtx", "dist") if k not in data.files]
            if missing:
                raise CalibrationError(f"{path}: .npz has no {missing[0]!r} array")
            matrix = np.asarray(data["mtx"], dtype=np.float64)
            dist = np.asarray(data["dist"], dtype=np.float64)
            size = data.get("size")
    except (OSError, ValueError, zipfile.BadZipFile) as err:
        raise CalibrationError(f"{path}: not a readable .npz archive: {err}") from None
    try:
        if size is not None and np.asarray(size).size == 2:
            width, height = (int(v) for v in np.asarray(size).reshape(2))
        elif matrix.shape == (3, 3):
            width, height = _guess_size(matrix)
        else:
            width = height = 0
        return CameraModel(matrix, dist, width, height)
    except CalibrationError as err:
        raise CalibrationError(f"{path}: {err}") from None
