"""`calibrate run`: folder of views -> detections -> diverse subset -> calibration files."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .boards import BoardSpec
from .coverage import coverage_grid, coverage_map, coverage_share
from .detect import ImageResult, ViewDetection, detect_all
from .images import scan_folder
from .io import atomic_write_bytes, write_calibration
from .select import select_diverse, view_features
from .solve import Calibration, CalibrationFailedError, calibrate

PREVIEW_NAME = "preview_undistorted.jpg"


@dataclass(frozen=True)
class RunOptions:
    """Knobs of one calibration run."""

    min_views: int = 10
    max_views: int = 60
    flags: int = 0
    workers: int | None = None
    progress: bool = True
    pattern: str = "*"


@dataclass(frozen=True, eq=False)
class RunReport:
    """What a run did: the calibration, what it wrote, and what it skipped."""

    calibration: Calibration
    images: int
    detected: int
    no_board: tuple[str, ...]
    unreadable: tuple[tuple[str, str], ...]
    coverage: np.ndarray
    written: tuple[Path, ...]
    detections: tuple[ViewDetection, ...]

    def summary(self) -> str:
        """Human-readable lines: RMS, views, skipped files, coverage map."""
        cal = self.calibration
        k = cal.camera_matrix
        lines = [
            f"RMS {cal.rms:.4f} px over {len(cal.view_names)} views "
            f"(board found in {self.detected} of {self.images} images)",
            f"fx {k[0, 0]:.2f}  fy {k[1, 1]:.2f}  cx {k[0, 2]:.2f}  cy {k[1, 2]:.2f}",
            "dist " + " ".join(f"{v:.5f}" for v in cal.dist),
        ]
        if cal.dropped:
            lines.append(
                "dropped outliers: " + ", ".join(f"{n} ({e:.2f} px)" for n, e in cal.dropped)
            )
        if self.no_board:
            lines.append("board not found: " + ", ".join(self.no_board))
        if self.unreadable:
            lines.append(
                "unreadable, skipped: " + ", ".join(f"{n} ({r})" for n, r in self.unreadable)
            )
        lines.append(f"coverage {coverage_share(self.coverage):.0%} of the image:")
        lines.append(coverage_map(self.coverage))
        lines += [f"wrote {p}" for p in self.written]
        return "\n".join(lines)


def _preview(folder: Path, calibration: Calibration) -> bytes:
    """JPEG bytes of the first used view, undistorted with the new calibration."""
    image = cv2.imread(
        str(folder / calibration.view_names[0]), cv2.IMREAD_COLOR | cv2.IMREAD_IGNORE_ORIENTATION
    )
    assert image is not None, "the view was read once already"
    undistorted = cv2.undistort(image, calibration.camera_matrix, calibration.dist)
    ok, data = cv2.imencode(".jpg", undistorted, [cv2.IMWRITE_JPEG_QUALITY, 90])
    if not ok:
        raise CalibrationFailedError("could not encode the undistorted preview")
    return data.tobytes()


def run_calibration(
    folder: Path, spec: BoardSpec, out_dir: Path | None = None, options: RunOptions | None = None
) -> RunReport:
    """Calibrate from every image in `folder`; write calibration.yaml/.npz and a preview."""
    options = options or RunOptions()
    out_dir = out_dir or folder
    scan = scan_folder(folder, options.pattern)
    results = detect_all(list(scan.images), spec, options.workers, options.progress)
    results = [
        r
        if r.error or r.size == scan.size
        else ImageResult(
            r.name,
            None,
            f"decodes as {r.size[0]}x{r.size[1]}, not {scan.size[0]}x{scan.size[1]}",  # type: ignore[index]  # a result without error has its size
        )
        for r in results
    ]
    unreadable = list(scan.unreadable) + [(r.name, r.error) for r in results if r.error]
    detections = [r.detection for r in results if r.detection is not None]
    no_board = tuple(r.name for r in results if r.detection is None and not r.error)
    if not detections:
        raise CalibrationFailedError(
            f"{folder}: board {spec.describe()} found in none of the {len(results)} images"
        )
    if len(detections) < options.min_views:
        raise CalibrationFailedError(
            f"{folder}: only {len(detections)} usable views (board {spec.describe()} found in "
            f"{len(detections)} of {len(results)} images); need at least {options.min_views} "
            "(lower it with --min-views)"
        )
    chosen = detections
    if len(detections) > options.max_views:
        features = np.array(
            [view_features(d.image_points, d.object_points, scan.size) for d in detections]
        )
        chosen = [detections[i] for i in select_diverse(features, options.max_views)]
    calibration = calibrate(chosen, scan.size, options.min_views, options.flags)
    grid = coverage_grid((d.image_points for d in chosen), scan.size)
    yaml_path, npz_path = write_calibration(out_dir, calibration, spec.describe())
    preview_path = out_dir / PREVIEW_NAME
    atomic_write_bytes(preview_path, _preview(folder, calibration))
    return RunReport(
        calibration=calibration,
        images=len(results) + len(scan.unreadable),
        detected=len(detections),
        no_board=no_board,
        unreadable=tuple(unreadable),
        coverage=grid,
        written=(yaml_path, npz_path, preview_path),
        detections=tuple(detections),
    )
