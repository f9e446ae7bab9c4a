"""Camera intrinsics: load any calibration file arena.config.calibration reads, rescale per frame
size, save Arena's own YAML."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from arena.config.calibration import (
    CalibrationError,
    principal_point_problem,
    read_calibration,
    write_calibration_yaml,
)


class FrameSizeError(ValueError):
    """A frame's size does not fit the calibration (different aspect ratio, or a file without a
    size whose principal point is not near the frame's centre)."""


@dataclass(frozen=True)
class CameraModel:
    """Pinhole intrinsics with OpenCV distortion coefficients for one image size.

    `width`/`height` None: the file stored no size (the seeds' .npz, .npy, picamera.yml), so the
    first frame's size is taken (`for_size`) once it is checked to fit the matrix.
    """

    matrix: np.ndarray
    dist: np.ndarray
    width: int | None
    height: int | None
    source: Path | None = field(default=None, compare=False)  # the file, for messages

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
        if (self.width is None) != (self.height is None):
            raise CalibrationError("image size needs both width and height, or neither")
        if self.width is not None and self.height is not None and min(self.width, self.height) <= 0:
            raise CalibrationError(f"image size must be positive, got {self.width}x{self.height}")
        object.__setattr__(self, "matrix", matrix)
        object.__setattr__(self, "dist", dist if dist.size else np.zeros(5))

    @property
    def size(self) -> tuple[int, int]:
        """(width, height); FrameSizeError while no frame has given a file without one its size."""
        if self.width is None or self.height is None:
            raise FrameSizeError(f"{self._named()} has no image size yet (no frame seen)")
        return self.width, self.height

    def _named(self) -> str:
        """How messages name this calibration."""
        return f"calibration file {self.source}" if self.source is not None else "the calibration"

    @classmethod
    def load(cls, path: Path) -> CameraModel:
        """Read a calibration file (arena.config.calibration's rules); CalibrationError names the
        file and the problem."""
        calibration = read_calibration(path)
        width, height = calibration.size if calibration.size is not None else (None, None)
        return cls(calibration.matrix, calibration.dist, width, height, calibration.path)

    def for_size(self, width: int, height: int) -> CameraModel:
        """These intrinsics for a frame of width x height (scaled when the aspect ratio matches;
        a model without a size takes this one if its principal point fits it)."""
        if self.width is None or self.height is None:
            problem = principal_point_problem(self.matrix, width, height)
            if problem is not None:
                raise FrameSizeError(
                    f"{self._named()} stores no image size and {problem}: it was made for "
                    "another size (arena calibrate convert IN OUT.yaml --width W --height H)"
                )
            return CameraModel(self.matrix, self.dist, width, height, self.source)
        if (width, height) == (self.width, self.height):
            return self
        sx, sy = width / self.width, height / self.height
        if not math.isclose(sx, sy, rel_tol=0.01):
            raise FrameSizeError(
                f"frame size {width}x{height} does not match the size {self.width}x{self.height} "
                f"of {self._named()} (different aspect ratio)"
            )
        scale = np.array([[sx, 0.0, 0.0], [0.0, sy, 0.0], [0.0, 0.0, 1.0]])
        matrix = scale @ self.matrix
        # Pixel centres: pixel i covers [i, i+1), so the principal point scales about -0.5.
        matrix[0, 2] = (self.matrix[0, 2] + 0.5) * sx - 0.5
        matrix[1, 2] = (self.matrix[1, 2] + 0.5) * sy - 0.5
        return CameraModel(matrix, self.dist.copy(), width, height, self.source)

    def save(self, path: Path) -> None:
        """Write Arena's own FileStorage YAML (with the image size), which `load` reads."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_calibration_yaml(path, self.matrix, self.dist, self.size)
