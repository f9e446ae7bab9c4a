"""The one check of a pinhole camera matrix, used wherever intrinsics enter: calibration files and
the intrinsics a renderer or a page is given."""

from __future__ import annotations

import numpy as np

# A tolerance for skew: fx * 1 % (OpenCV's calibrations carry none; some tools round to a few px).
MAX_SKEW = 0.01
MAX_ASPECT = 5.0  # fx / fy further apart than this is no camera


def matrix_problem(matrix: np.ndarray) -> str | None:
    """Why `matrix` is no camera's 3x3 intrinsic matrix, or None; the reason reads after "has a
    camera matrix "."""
    m = np.asarray(matrix, np.float64)
    if m.shape != (3, 3) or not np.isfinite(m).all():
        return "that is not a finite 3x3 matrix"
    fx, fy = m[0, 0], m[1, 1]
    if fx <= 0 or fy <= 0 or not np.allclose(m[2], (0, 0, 1)):
        return "without positive fx, fy and last row 0 0 1"
    skewed = abs(m[0, 1]) > MAX_SKEW * fx or abs(m[1, 0]) > 1e-9 * fy
    if skewed or m[0, 2] <= 0 or m[1, 2] <= 0 or not 1 / MAX_ASPECT < fx / fy < MAX_ASPECT:
        return (
            "that is not a camera matrix (skew, a principal point at or left of the image's "
            f"corner, or fx and fy more than {MAX_ASPECT:g} times apart)"
        )
    return None
