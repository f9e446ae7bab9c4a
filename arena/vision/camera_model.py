"""Camera intrinsics: load/save OpenCV FileStorage YAML or the seeds' .npz, rescale per frame size."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from arena.config.calibration import CalibrationError, read_calibration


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
        """Read a calibration file (arena.config.calibration's rules); CalibrationError names the
        file and the problem."""
        calibration = read_calibration(path)
        return cls(calibration.matrix, calibration.dist, *calibration.image_size)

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
