"""Capture calibration views: reject blurry and duplicate frames, store NNN.jpg, track coverage."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .boards import BoardSpec
from .coverage import GRID, coverage_grid, coverage_share
from .detect import detect_gray
from .io import NPZ_NAME, YAML_NAME, atomic_write_bytes
from .run import PREVIEW_NAME
from .select import view_features
from .sources import FrameError

# Feature distances under which a new view adds nothing: centre/size in image fractions, tilt.
DUPLICATE_LIMITS = np.array([0.03, 0.03, 0.03, 0.05, 0.05])
MAX_CONSECUTIVE_FAILURES = 5


def sharpness(gray: np.ndarray) -> float:
    """Variance of the Laplacian: low for blurred frames."""
    return float(cv2.Laplacian(gray, cv2.CV_64F).var())


@dataclass(frozen=True)
class CaptureSettings:
    """What a capture keeps and when it stops."""

    count: int = 30
    blur_threshold: float = 100.0
    interval_s: float | None = None  # None: shoot on Enter
    max_frames: int | None = None


@dataclass(frozen=True)
class ViewVerdict:
    """What happened to one frame."""

    kept: bool
    reason: str
    sharpness: float
    path: Path | None = None


@dataclass
class CaptureSession:
    """The views kept so far in one `<root>/<W>x<H>/` folder and their coverage."""

    folder: Path
    spec: BoardSpec
    size: tuple[int, int]
    settings: CaptureSettings
    features: list[np.ndarray] = field(default_factory=list)
    corners: list[np.ndarray] = field(default_factory=list)
    rejected: dict[str, int] = field(default_factory=dict)

    @property
    def kept(self) -> int:
        """Number of views stored."""
        return len(self.corners)

    def coverage(self) -> np.ndarray:
        """Coverage grid of the kept views."""
        return coverage_grid(self.corners, self.size, GRID)

    def _reject(self, reason: str, detail: str, score: float) -> ViewVerdict:
        """Count and describe a rejected frame."""
        self.rejected[reason] = self.rejected.get(reason, 0) + 1
        return ViewVerdict(False, f"{reason} ({detail})" if detail else reason, score)

    def offer(self, image: np.ndarray) -> ViewVerdict:
        """Judge one frame; store it as the next NNN.jpg when it is sharp, has the board, is new."""
        height, width = image.shape[:2]
        if (width, height) != self.size:
            return self._reject("size changed", f"{width}x{height}", 0.0)
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        score = sharpness(gray)
        if score < self.settings.blur_threshold:
            return self._reject(
                "blurry", f"sharpness {score:.0f} < {self.settings.blur_threshold:g}", score
            )
        detection = detect_gray("frame", gray, self.spec)
        if detection is None:
            return self._reject("no board", "", score)
        features = view_features(detection.image_points, detection.object_points, self.size)
        for index, kept in enumerate(self.features):
            if (np.abs(features - kept) < DUPLICATE_LIMITS).all():
                return self._reject("duplicate", f"of {index:03d}.jpg", score)
        ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 95])
        if not ok:
            return self._reject("encode failed", "", score)
        path = self.folder / f"{self.kept:03d}.jpg"
        atomic_write_bytes(path, data.tobytes())
        self.features.append(features)
        self.corners.append(detection.image_points)
        return ViewVerdict(True, "kept", score, path)

    def status(self) -> str:
        """One line: kept count, rejections, coverage."""
        rejected = ", ".join(f"{k} {v}" for k, v in sorted(self.rejected.items())) or "none"
        return (
            f"kept {self.kept}/{self.settings.count} | rejected: {rejected} | "
            f"coverage {coverage_share(self.coverage()):.0%}"
        )


def existing_outputs(folder: Path) -> list[Path]:
    """Views and calibration files already in `folder` that a new capture would replace."""
    if not folder.is_dir():
        return []
    names = {YAML_NAME, NPZ_NAME, PREVIEW_NAME}
    return sorted(
        p for p in folder.iterdir() if p.name in names or (p.suffix == ".jpg" and p.stem.isdigit())
    )


def _start_session(
    image: np.ndarray,
    camera_root: Path,
    spec: BoardSpec,
    settings: CaptureSettings,
    confirm_overwrite: Callable[[Path, list[Path]], bool],
) -> CaptureSession | None:
    """The session in the folder for the first frame's size; None if overwriting is declined."""
    size = (image.shape[1], image.shape[0])
    folder = camera_root / f"{size[0]}x{size[1]}"
    old = existing_outputs(folder)
    if old:
        if not confirm_overwrite(folder, old):
            return None
        for path in old:
            path.unlink()
    folder.mkdir(parents=True, exist_ok=True)
    return CaptureSession(folder, spec, size, settings)


async def run_capture(
    source,
    camera_root: Path,
    spec: BoardSpec,
    settings: CaptureSettings,
    confirm_overwrite: Callable[[Path, list[Path]], bool],
    wait_for_enter: Callable[[], Awaitable[bool]],
    report: Callable[[ViewVerdict, CaptureSession | None], None],
) -> CaptureSession | None:
    """Pull frames from `source` until `settings.count` views are kept (or frames/input run out).

    Returns None when the user declines to overwrite an existing calibration.
    """
    session: CaptureSession | None = None
    frames = failures = 0
    while session is None or session.kept < settings.count:
        if settings.interval_s is None and not await wait_for_enter():
            break
        try:
            image = await source.grab()
            failures = 0
        except FrameError as err:
            failures += 1
            if failures >= MAX_CONSECUTIVE_FAILURES:
                raise
            report(ViewVerdict(False, f"no frame ({err})", 0.0), session)
            await asyncio.sleep(settings.interval_s or 0.0)
            continue
        if session is None:
            session = _start_session(image, camera_root, spec, settings, confirm_overwrite)
            if session is None:
                return None
        verdict = await asyncio.to_thread(session.offer, image)
        report(verdict, session)
        frames += 1
        if settings.max_frames is not None and frames >= settings.max_frames:
            break
        if settings.interval_s and session.kept < settings.count:
            await asyncio.sleep(settings.interval_s)
    return session
