"""Local frame sources: an OpenCV capture device, a video file and a folder of images."""

from __future__ import annotations

import asyncio
import itertools
import logging
import math
import time
from collections.abc import AsyncIterator, Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import cv2

from arena.model.backoff import Backoff
from arena.vision.frames import Frame, FrameSource, SourceError, SourceStatus, checked_latency

_LOGGER = logging.getLogger(__name__)
IMAGE_SUFFIXES = frozenset({".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp"})


class _Pacer:
    """Sleeps so that frames come out at `fps` (replaying a recording as if it were live)."""

    def __init__(self, fps: float) -> None:
        """Pace at `fps` frames a second, starting now."""
        self._period = 1.0 / fps
        self._next = time.monotonic()

    async def wait(self) -> None:
        """Sleep until the next frame is due."""
        self._next += self._period
        delay = self._next - time.monotonic()
        if delay > 0:
            await asyncio.sleep(delay)
        else:
            self._next = time.monotonic()  # behind: do not burst to catch up


class _CaptureSource(FrameSource):
    """A cv2.VideoCapture used from one dedicated thread (backends are not thread-safe)."""

    def __init__(self, name: str) -> None:
        """Create the source with its own capture thread."""
        super().__init__(name)
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix=f"capture {name}")
        self._capture: Any = None

    async def _call(self, func: Callable[..., Any], *args: Any) -> Any:
        """Run `func` on the capture thread."""
        return await asyncio.get_running_loop().run_in_executor(self._executor, func, *args)

    def _release(self) -> None:
        """Release the capture, if open (capture thread)."""
        if self._capture is not None:
            self._capture.release()
            self._capture = None


class DeviceSource(_CaptureSource):
    """A camera by OpenCV device index, with fixed resolution, rate and focus (autofocus off)."""

    def __init__(
        self,
        index: int,
        width: int | None = None,
        height: int | None = None,
        fps: float | None = None,
        focus: float | None = None,
        backoff: Backoff | None = None,
        clock: Callable[[], float] = time.monotonic,
        latency_s: float = 0.0,
    ) -> None:
        """Create a source for device `index`; None settings keep the device's defaults. A
        frame's capture time is when the device handed it over less `latency_s`."""
        super().__init__(f"device {index}")
        self.index = index
        self.settings = (width, height, fps, focus)
        self.backoff = backoff or Backoff()
        self.clock = clock
        self.latency_s = checked_latency(latency_s)

    def _open(self) -> None:
        """Open the device and pin its settings (capture thread)."""
        capture = cv2.VideoCapture(self.index)
        if not capture.isOpened():
            capture.release()
            raise OSError(f"cannot open camera device {self.index}")
        width, height, fps, focus = self.settings
        wanted = [
            (cv2.CAP_PROP_FRAME_WIDTH, width),
            (cv2.CAP_PROP_FRAME_HEIGHT, height),
            (cv2.CAP_PROP_FPS, fps),
        ]
        # A calibration holds only for the focus it was made at: autofocus always off, and the
        # configured focus pinned (without one the lens stays where it is now).
        wanted.append((cv2.CAP_PROP_AUTOFOCUS, 0))
        if focus is not None:
            wanted.append((cv2.CAP_PROP_FOCUS, focus))
        for prop, value in wanted:
            if value is not None and not capture.set(prop, float(value)):
                _LOGGER.warning("%s: the device ignored property %s=%s", self.name, prop, value)
        self._capture = capture

    def _read(self) -> Any:
        """Read one frame; OSError when the device gives none (capture thread)."""
        ok, image = self._capture.read()
        if not ok or image is None:
            raise OSError(f"camera device {self.index} returned no frame")
        return image

    async def frames(self) -> AsyncIterator[Frame]:
        """Yield decoded frames forever; reopen the device with backoff when it fails."""
        seq = 0
        try:
            while True:
                try:
                    if self._capture is None:
                        await self._call(self._open)
                    image = await self._call(self._read)
                except OSError as err:
                    await self._call(self._release)
                    self._offline(str(err))
                    self.reconnects += 1
                    await asyncio.sleep(self.backoff.next_delay())
                    continue
                self.backoff.reset()
                self._streaming()
                seq += 1
                yield Frame(seq=seq, t=self.clock() - self.latency_s, image=image)
        finally:
            await self._call(self._release)


class VideoFileSource(_CaptureSource):
    """Frames of a video file with the file's own timestamps (or paced at fps, as if live)."""

    def __init__(
        self, path: Path, fps: float | None = None, realtime: bool = False, loop: bool = False
    ) -> None:
        """Create a source for `path`; `realtime` paces at the file's rate, stamped now."""
        self.loop = loop
        super().__init__(str(path))
        self.path = path
        self.fps = fps
        self.realtime = realtime
        self.live = realtime

    def _open(self) -> float:
        """Open the file; return its frame rate (capture thread)."""
        capture = cv2.VideoCapture(str(self.path))
        if not capture.isOpened():
            capture.release()
            raise SourceError(f"{self.path}: cannot open as a video file")
        self._capture = capture
        rate = capture.get(cv2.CAP_PROP_FPS)
        return self.fps or (rate if math.isfinite(rate) and rate > 0 else 30.0)

    def _read(self) -> tuple[Any, float]:
        """Read one frame and its media time in seconds (capture thread)."""
        ok, image = self._capture.read()
        return (image if ok else None), self._capture.get(cv2.CAP_PROP_POS_MSEC) / 1000.0

    async def frames(self) -> AsyncIterator[Frame]:
        """Yield every frame of the file once (or over and over with `loop`), then end."""
        try:
            fps = await self._call(self._open)
            self._streaming()
            pacer = _Pacer(fps) if self.realtime else None
            seq, last_t = 0, -math.inf
            while True:
                image, media_t = await self._call(self._read)
                if image is None and self.loop and seq > 0:
                    await self._call(self._release)
                    await self._call(self._open)
                    last_t = -math.inf
                    image, media_t = await self._call(self._read)
                if image is None:
                    break
                # Containers without timestamps report 0 or go backwards: fall back to seq / fps.
                t = media_t if math.isfinite(media_t) and media_t > last_t else seq / fps
                last_t = t
                if pacer is not None:
                    await pacer.wait()
                    t = time.monotonic()
                yield Frame(seq=seq, t=t, image=image)
                seq += 1
        finally:
            self.status = SourceStatus.ENDED
            await self._call(self._release)


class ImageFolderSource(FrameSource):
    """The images of a folder sorted by name, as encoded bytes; t = index / fps."""

    def __init__(
        self, folder: Path, fps: float = 30.0, realtime: bool = False, loop: bool = False
    ) -> None:
        """Create a source for `folder`; raises SourceError when it holds no images."""
        self.loop = loop
        super().__init__(str(folder))
        self.paths = sorted(
            p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()
        )
        if not self.paths:
            raise SourceError(f"{folder}: no images ({', '.join(sorted(IMAGE_SUFFIXES))})")
        self.fps = fps
        self.realtime = realtime
        self.live = realtime
        self.unreadable = 0

    async def frames(self) -> AsyncIterator[Frame]:
        """Yield each image in name order, once (or over and over with `loop`), then end."""
        self._streaming()
        pacer = _Pacer(self.fps) if self.realtime else None
        ordered = itertools.cycle(self.paths) if self.loop else iter(self.paths)
        for seq, path in enumerate(ordered):
            try:
                data = await asyncio.to_thread(path.read_bytes)
            except OSError as err:
                self.unreadable += 1
                _LOGGER.warning("%s: cannot read: %s", path, err)
                continue
            t = seq / self.fps
            if pacer is not None:
                await pacer.wait()
                t = time.monotonic()
            yield Frame(seq=seq, t=t, data=data)
        self.status = SourceStatus.ENDED
