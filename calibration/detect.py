"""Board corner detection for one image, and over many images in parallel with a progress bar."""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .boards import BoardSpec, CharucoSpec, ChessboardSpec

# The corner search runs on an image no larger than this; cornerSubPix then refines at full size.
SEARCH_MAX_PX = 1000
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-4)
_MIN_CHARUCO_CORNERS = 6


@dataclass(frozen=True, eq=False)
class ViewDetection:
    """The board corners found in one image: pixel points and their board positions."""

    name: str
    image_points: np.ndarray  # (N, 2) float32, pixels
    object_points: np.ndarray  # (N, 3) float32, metres on the board


@dataclass(frozen=True, eq=False)
class ImageResult:
    """The outcome for one image file: a detection, no board, or unreadable."""

    name: str
    detection: ViewDetection | None
    error: str | None = None
    size: tuple[int, int] | None = None


def _subpix_window(corners: np.ndarray, cols: int) -> int:
    """Half-size of the cornerSubPix window: at most 11 px, under half the corner spacing.

    A fixed 11 px window (OpenCV's samples) reaches the neighbouring corner on small boards
    and drags the refined corner by pixels (left02 of OpenCV's set: 1.2 px RMS instead of 0.2).
    """
    grid = corners.reshape(-1, cols, 2)
    spacing = min(
        float(np.linalg.norm(np.diff(grid, axis=1), axis=2).min()),
        float(np.linalg.norm(np.diff(grid, axis=0), axis=2).min()) if grid.shape[0] > 1 else 1e9,
    )
    return int(max(2, min(11, spacing * 0.45)))


def find_chessboard(gray: np.ndarray, spec: ChessboardSpec) -> np.ndarray | None:
    """Inner corners (N, 2) float32 of `spec` in a grayscale image, or None."""
    height, width = gray.shape[:2]
    scale = min(1.0, SEARCH_MAX_PX / max(width, height))
    small = gray
    if scale < 1.0:
        small = cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
    found, corners = cv2.findChessboardCorners(small, (spec.cols, spec.rows), flags=flags)
    if not found:
        return None
    corners = corners.astype(np.float32)
    if scale < 1.0:
        # Map pixel centres of the small image back to the full image.
        corners = (corners + 0.5) / scale - 0.5
    window = _subpix_window(corners, spec.cols)
    cv2.cornerSubPix(gray, corners, (window, window), (-1, -1), _SUBPIX_CRITERIA)
    return corners.reshape(-1, 2)


_local = threading.local()


def _charuco_detector(
    spec: CharucoSpec,
) -> tuple[cv2.aruco.CharucoBoard, cv2.aruco.CharucoDetector]:
    """One CharucoDetector per thread and board spec (a detector is not shared across threads)."""
    cache = _local.__dict__.setdefault("detectors", {})
    if spec not in cache:
        board = spec.cv_board()
        cache[spec] = (board, cv2.aruco.CharucoDetector(board))
    return cache[spec]


def find_charuco(gray: np.ndarray, spec: CharucoSpec) -> tuple[np.ndarray, np.ndarray] | None:
    """(image points (N, 2), object points (N, 3)) of the ChArUco corners seen, or None."""
    board, detector = _charuco_detector(spec)
    corners, ids, _marker_corners, _marker_ids = detector.detectBoard(gray)
    if ids is None or len(ids) < _MIN_CHARUCO_CORNERS:
        return None
    if board.checkCharucoCornersCollinear(ids):
        return None
    # OpenCV's stubs want a list of corner arrays; detectBoard's one (N, 1, 2) array works.
    object_points, image_points = board.matchImagePoints(corners, ids)  # type: ignore[call-overload]
    return (
        image_points.reshape(-1, 2).astype(np.float32),
        object_points.reshape(-1, 3).astype(np.float32),
    )


def detect_gray(name: str, gray: np.ndarray, spec: BoardSpec) -> ViewDetection | None:
    """Detect `spec` in one grayscale image."""
    if isinstance(spec, ChessboardSpec):
        corners = find_chessboard(gray, spec)
        if corners is None:
            return None
        return ViewDetection(name, corners, spec.object_points())
    found = find_charuco(gray, spec)
    if found is None:
        return None
    return ViewDetection(name, found[0], found[1])


def detect_file(path: Path, spec: BoardSpec) -> ImageResult:
    """Read one image file and detect the board in it."""
    # Raw sensor orientation: EXIF rotation would swap width and height of some phone shots.
    gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE | cv2.IMREAD_IGNORE_ORIENTATION)
    if gray is None:
        return ImageResult(path.name, None, "unreadable by OpenCV")
    size = (gray.shape[1], gray.shape[0])
    return ImageResult(path.name, detect_gray(path.name, gray, spec), size=size)


def detect_all(
    paths: list[Path], spec: BoardSpec, workers: int | None = None, progress: bool = True
) -> list[ImageResult]:
    """Detect the board in every image, in parallel over all cores, in input order."""
    from tqdm import tqdm

    workers = workers or os.cpu_count() or 1
    bar = tqdm(total=len(paths), desc="corners", unit="img", disable=not progress)
    results: dict[int, ImageResult] = {}
    try:
        if workers == 1 or len(paths) < 2:
            for index, path in enumerate(paths):
                results[index] = detect_file(path, spec)
                bar.update()
        else:
            # Threads, not processes: every OpenCV call releases the GIL, and threads avoid the
            # fork-after-OpenCV-threads deadlock and the re-import of __main__ of spawned workers.
            with ThreadPoolExecutor(workers, thread_name_prefix="corners") as pool:
                futures = {pool.submit(detect_file, p, spec): i for i, p in enumerate(paths)}
                for future in as_completed(futures):
                    results[futures[future]] = future.result()
                    bar.update()
    finally:
        bar.close()
    return [results[i] for i in range(len(paths))]
