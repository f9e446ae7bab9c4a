"""The one check of a camera matrix: calibration files and Intrinsics both refuse what it refuses."""

from __future__ import annotations

import numpy as np
import pytest

from arena.model.fpv import Intrinsics
from arena.model.intrinsics import matrix_problem

GOOD = np.array([[1400.0, 0.0, 960.0], [0.0, 1398.0, 540.0], [0.0, 0.0, 1.0]])


def _with(row: int, col: int, value: float) -> np.ndarray:
    changed = GOOD.copy()
    changed[row, col] = value
    return changed


@pytest.mark.parametrize(
    ("matrix", "reason"),
    [
        (GOOD[:2], "not a finite 3x3 matrix"),
        (_with(1, 2, np.inf), "not a finite 3x3 matrix"),
        (_with(0, 0, -1400.0), "without positive fx"),
        (_with(2, 0, 0.5), "last row 0 0 1"),
        (_with(0, 1, 300.0), "not a camera matrix"),  # skew
        (_with(0, 2, -960.0), "not a camera matrix"),  # principal point left of the image
        (_with(1, 1, 200.0), "not a camera matrix"),  # fx and fy 7 times apart
    ],
)
def test_a_matrix_no_camera_has_is_refused_with_the_reason(matrix: np.ndarray, reason: str) -> None:
    problem = matrix_problem(matrix)
    assert problem is not None and reason in problem


def test_a_camera_matrix_passes_and_intrinsics_refuse_what_the_check_refuses() -> None:
    assert matrix_problem(GOOD) is None
    assert Intrinsics.from_matrix(GOOD, np.zeros(5), 1920, 1080).fx == 1400.0
    with pytest.raises(ValueError, match="not a camera matrix"):
        Intrinsics.from_matrix(_with(1, 1, 200.0), np.zeros(5), 1920, 1080)
