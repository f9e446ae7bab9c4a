"""Camera calibration from board detections, dropping outlier views and recalibrating."""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from .detect import ViewDetection

_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-9)


class CalibrationFailedError(ValueError):
    """Calibration cannot proceed (too few views, solver failure)."""


@dataclass(frozen=True, eq=False)
class Calibration:
    """A solved camera: intrinsics, distortion, the fit and each used view's board pose."""

    camera_matrix: np.ndarray
    dist: np.ndarray
    image_size: tuple[int, int]
    rms: float
    view_names: tuple[str, ...]
    per_view_errors: np.ndarray
    rvecs: np.ndarray  # (N, 3) board->camera Rodrigues vectors
    tvecs: np.ndarray  # (N, 3) metres
    dropped: tuple[tuple[str, float], ...] = ()
    flags: int = 0


def solve_once(
    views: list[ViewDetection], image_size: tuple[int, int], flags: int = 0
) -> Calibration:
    """One cv2.calibrateCamera over `views`."""
    object_points = [v.object_points.reshape(-1, 1, 3).astype(np.float32) for v in views]
    image_points = [v.image_points.reshape(-1, 1, 2).astype(np.float32) for v in views]
    try:
        rms, matrix, dist, rvecs, tvecs, _si, _se, errors = cv2.calibrateCameraExtended(
            object_points, image_points, image_size, None, None, flags=flags, criteria=_CRITERIA
        )  # type: ignore[call-overload]  # OpenCV's stubs have no None for the initial guesses
    except cv2.error as err:
        raise CalibrationFailedError(f"calibration failed in OpenCV: {err.msg.strip()}") from None
    if not np.isfinite(matrix).all() or not np.isfinite(dist).all():
        raise CalibrationFailedError(
            "calibration diverged (non-finite result); add more varied views"
        )
    return Calibration(
        camera_matrix=matrix,
        dist=dist.ravel(),
        image_size=image_size,
        rms=float(rms),
        view_names=tuple(v.name for v in views),
        per_view_errors=np.asarray(errors, np.float64).ravel(),
        rvecs=np.asarray(rvecs, np.float64).reshape(-1, 3),
        tvecs=np.asarray(tvecs, np.float64).reshape(-1, 3),
        flags=flags,
    )


def outlier_views(errors: np.ndarray, factor: float, floor_px: float) -> np.ndarray:
    """Indices of views whose RMS error exceeds both `factor` x the median and `floor_px`."""
    limit = max(factor * float(np.median(errors)), floor_px)
    return np.flatnonzero(errors > limit)


def calibrate(
    views: list[ViewDetection],
    image_size: tuple[int, int],
    min_views: int = 10,
    flags: int = 0,
    outlier_factor: float = 3.0,
    outlier_floor_px: float = 1.0,
    max_rounds: int = 3,
) -> Calibration:
    """Calibrate, then drop views with outlying reprojection error and recalibrate."""
    if len(views) < min_views:
        raise CalibrationFailedError(
            f"only {len(views)} usable views; need at least {min_views} (--min-views)"
        )
    kept = list(views)
    dropped: list[tuple[str, float]] = []
    result = solve_once(kept, image_size, flags)
    for _ in range(max_rounds):
        bad = outlier_views(result.per_view_errors, outlier_factor, outlier_floor_px)
        if len(bad) == 0 or len(kept) - len(bad) < min_views:
            break
        dropped += [(kept[i].name, float(result.per_view_errors[i])) for i in bad]
        bad_set = set(bad.tolist())
        kept = [v for i, v in enumerate(kept) if i not in bad_set]
        result = solve_once(kept, image_size, flags)
    return replace(result, dropped=tuple(dropped))


def board_pose(
    view: ViewDetection, camera_matrix: np.ndarray, dist: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The board pose (rvec, tvec) in the camera frame for one view under given intrinsics."""
    ok, rvec, tvec = cv2.solvePnP(
        view.object_points.astype(np.float64),
        view.image_points.astype(np.float64),
        camera_matrix,
        dist,
        flags=cv2.SOLVEPNP_ITERATIVE,
    )
    if not ok:
        raise CalibrationFailedError(f"{view.name}: no board pose")
    return rvec.ravel(), tvec.ravel()
