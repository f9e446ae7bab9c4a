"""Frame sources by spec: IP Webcam URL (stream or shots), device index, video file, image folder."""

from __future__ import annotations

from pathlib import Path
from urllib.parse import urlsplit

from arena.config import CameraConfig
from arena.model.backoff import Backoff
from arena.vision.frames import Frame, FrameSource, LatestFrame, SourceError, SourceStatus
from arena.vision.sources_local import DeviceSource, ImageFolderSource, VideoFileSource

# The HTTP sources (arena.vision.sources_http) are imported only for a URL: aiohttp takes a
# tenth of a second to import, which `arena track` on a folder does not need.

__all__ = [
    "Backoff",
    "DeviceSource",
    "Frame",
    "FrameSource",
    "ImageFolderSource",
    "LatestFrame",
    "SourceError",
    "SourceStatus",
    "VideoFileSource",
    "open_source",
    "source_for_camera",
]


def open_source(
    spec: str,
    *,
    mode: str = "mjpeg",
    fps: float | None = None,
    width: int | None = None,
    height: int | None = None,
    focus: float | None = None,
    realtime: bool = False,
    loop: bool = False,
    base_dir: Path | None = None,
    latency_s: float = 0.0,
) -> FrameSource:
    """The source a user means by `spec`; raises SourceError naming what was expected.

    A URL of a still image (`/shot.jpg`, `/photo.jpg`) is polled like `mode = "shot"`.
    `realtime` replays files at their rate stamped with the monotonic clock (the live pipeline);
    otherwise files yield every frame as fast as they are read, with media time (`arena track`).
    `latency_s`: a live camera's (URL, device) capture to arrival, taken off unstamped frames'
    arrival; files have their own times.
    """
    spec = spec.strip()
    if spec.lower().startswith(("http://", "https://")):
        from arena.vision.sources_http import MjpegSource, ShotSource

        if mode == "shot" or urlsplit(spec).path.lower().endswith((".jpg", ".jpeg")):
            return ShotSource(spec, fps=fps, latency_s=latency_s)
        if mode != "mjpeg":
            raise SourceError(f"{spec}: unknown HTTP mode {mode!r} (mjpeg, shot)")
        return MjpegSource(spec, latency_s=latency_s)
    if spec.isdigit():
        return DeviceSource(
            int(spec), width=width, height=height, fps=fps, focus=focus, latency_s=latency_s
        )
    path = Path(spec).expanduser()
    if not path.is_absolute() and base_dir is not None and (base_dir / path).exists():
        path = base_dir / path
    if path.is_dir():
        return ImageFolderSource(path, fps=fps or 30.0, realtime=realtime, loop=loop)
    if path.is_file():
        return VideoFileSource(path, fps=fps, realtime=realtime, loop=loop)
    raise SourceError(
        f"{spec}: not an http(s) URL, a device index, an image folder or a video file"
    )


def source_for_camera(camera: CameraConfig, base_dir: Path | None = None) -> FrameSource:
    """The live source of a configured camera (files replayed in real time)."""
    return open_source(
        camera.source,
        mode=camera.mode,
        fps=camera.fps,
        width=camera.width,
        height=camera.height,
        focus=camera.focus,
        realtime=True,
        loop=camera.loop,
        base_dir=base_dir,
        latency_s=camera.latency_s,
    )
