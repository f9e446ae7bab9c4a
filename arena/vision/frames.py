"""Frames, the frame-source interface, backoff, the latest-frame-wins handoff and decoding."""

from __future__ import annotations

import asyncio
import logging
import math
import time
from abc import ABC, abstractmethod
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from enum import StrEnum

import cv2
import numpy as np
import simplejpeg

from arena.tasks import start_task, stop_tasks
from arena.vision.mjpeg import jpeg_has_exif

_LOGGER = logging.getLogger(__name__)

# `[[cameras]] latency_s`'s bound: a camera further behind is no live camera, and its poses would
# come close to the end of the track's replay history (EkfParams.history_s, 1 s).
MAX_LATENCY_S = 0.5


class SourceError(ValueError):
    """A frame source cannot be opened at all (bad spec, missing file, empty folder)."""


@dataclass(frozen=True, slots=True, eq=False)
class Frame:
    """One captured frame: encoded bytes (JPEG, PNG) or a decoded BGR image, never both."""

    seq: int
    t: float  # capture time: monotonic clock for live sources, media time for files
    data: bytes | None = None
    image: np.ndarray | None = None
    stamped: bool = False  # `t` is the camera's own capture time, not the arrival time


def checked_latency(latency_s: float) -> float:
    """A live camera's latency (capture to arrival, seconds), refused unless finite and 0..1."""
    if not (math.isfinite(latency_s) and 0.0 <= latency_s <= MAX_LATENCY_S):
        raise ValueError(f"a camera latency is 0..{MAX_LATENCY_S:g} s, not {latency_s}")
    return float(latency_s)


class SourceStatus(StrEnum):
    """Whether a source delivers frames (the `source_status` of `/api/cameras`)."""

    CONNECTING = "connecting"
    STREAMING = "streaming"
    OFFLINE = "offline"
    ENDED = "ended"


class FrameSource(ABC):
    """Something that yields frames; `live` ones keep producing whether or not anyone reads."""

    live = True

    def __init__(self, name: str) -> None:
        """Create a source called `name` (its spec, for messages)."""
        self.name = name
        self.status = SourceStatus.CONNECTING
        self.error = ""
        # `error` in words for someone who is not running the server (a player): "" when the
        # source has none; the raw error is for the log and the operator.
        self.hint = ""
        self.reconnects = 0
        # Called after `status` or `error` changed (a viewer is told its camera went away).
        self.on_status: Callable[[FrameSource], None] | None = None

    @abstractmethod
    def frames(self) -> AsyncIterator[Frame]:
        """Yield frames until the source ends (files) or forever (cameras)."""

    def _offline(self, error: str, hint: str = "") -> None:
        """Mark the source offline (logging only changes); `hint`: the error in plain words."""
        if self.status != SourceStatus.OFFLINE or error != self.error:
            _LOGGER.warning("%s: offline: %s", self.name, error)
            self.status = SourceStatus.OFFLINE
            self.error = error
            self.hint = hint
            self._changed()

    def _streaming(self) -> None:
        if self.status != SourceStatus.STREAMING:
            _LOGGER.debug("%s: streaming", self.name)
            self.status = SourceStatus.STREAMING
            self.error = self.hint = ""
            self._changed()

    def _changed(self) -> None:
        """Tell `on_status` (a failing listener is logged, never stops the source)."""
        if self.on_status is not None:
            try:
                self.on_status(self)
            except Exception:
                _LOGGER.exception("%s: status listener failed", self.name)


class LatestFrame:
    """Reads a source in its own task and keeps only the newest frame for a slower consumer.

    A frame that is replaced before anyone took it is dropped and counted; nothing queues.
    """

    def __init__(self, source: FrameSource, clock: Callable[[], float] = time.monotonic) -> None:
        """Wrap `source`; call start() to begin reading. `clock` stamps each frame's arrival."""
        self.source = source
        self._clock = clock
        self.dropped = 0
        self.received = 0
        self.arrived_t: float | None = None  # when the newest frame came (`clock`), None before
        self.taken_arrived_t = 0.0  # when the frame `get` returned last had come (`clock`)
        self._pending: Frame | None = None
        self._pending_arrived_t = 0.0
        self._event = asyncio.Event()
        self._task: asyncio.Task[None] | None = None
        self._ended = False
        self._failure: BaseException | None = None

    async def start(self) -> None:
        """Start the reading task."""
        if self._task is None:
            self._task = start_task(self._pump(), f"frames {self.source.name}")

    async def stop(self) -> None:
        """Cancel the reading task and wait for it to finish."""
        await stop_tasks(self._task)
        self._task = None
        self._ended = True
        self._event.set()

    async def get(self) -> Frame | None:
        """The newest frame not taken yet (waits for one); None when the source has ended."""
        while self._pending is None:
            if self._failure is not None:
                raise self._failure
            if self._ended:
                return None
            await self._event.wait()
            self._event.clear()
        frame, self._pending = self._pending, None
        self.taken_arrived_t = self._pending_arrived_t
        return frame

    async def _pump(self) -> None:
        """Read the source, keeping only the newest frame; remember why it ended."""
        try:
            async for frame in self.source.frames():
                self.received += 1
                self.arrived_t = self._clock()
                if self._pending is not None:
                    self.dropped += 1
                self._pending = frame
                self._pending_arrived_t = self.arrived_t
                self._event.set()
        except asyncio.CancelledError:
            raise
        except Exception as err:
            # Surfaces in get(): a source that cannot even open is the caller's error to report.
            self._failure = err
        self._ended = True
        self._event.set()


def decode_gray(frame: Frame) -> tuple[np.ndarray | None, float]:
    """Grayscale pixels of a frame and the milliseconds it took; None when it is not an image."""
    start = time.perf_counter()
    if frame.data is not None:
        gray = gray_from_bytes(frame.data)
    else:
        gray = None if frame.image is None else gray_from_image(frame.image)
    return gray, (time.perf_counter() - start) * 1e3


def gray_from_bytes(data: bytes) -> np.ndarray | None:
    """Grayscale pixels of an encoded image (JPEG, PNG, BMP, TIFF, WebP); None unless complete."""
    # A truncated JPEG decodes to a partly grey picture with only a warning: require EOI (maybe
    # followed by padding). The other formats fail to decode when truncated.
    is_jpeg = data[:2] == b"\xff\xd8"
    if len(data) < 8 or (is_jpeg and b"\xff\xd9" not in data[-64:]):
        return None
    if is_jpeg and not jpeg_has_exif(data):
        gray = _jpeg_gray(data)
        if gray is not None:
            return gray
    try:
        return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    except cv2.error:  # a header OpenCV refuses (absurd size): not an image, no crash
        return None


def _jpeg_gray(data: bytes) -> np.ndarray | None:
    """libjpeg-turbo's grayscale decode through simplejpeg: the pixels cv2.imdecode gives, about
    a quarter faster. None for what its strict mode refuses (corrupt data, an odd colour space):
    OpenCV's decoder decides about those."""
    try:
        image = simplejpeg.decode_jpeg(data, colorspace="GRAY")
    except ValueError:
        return None
    return image.reshape(image.shape[:2])


def gray_from_image(image: np.ndarray) -> np.ndarray | None:
    """Grayscale pixels of a decoded 8-bit gray, BGR or BGRA image; None for anything else."""
    if image.dtype != np.uint8 or image.size == 0:
        return None
    if image.ndim == 2:
        return image
    if image.ndim != 3 or image.shape[2] not in _TO_GRAY:
        return None
    code = _TO_GRAY[image.shape[2]]
    return image.reshape(image.shape[:2]) if code is None else cv2.cvtColor(image, code)


_TO_GRAY = {1: None, 3: cv2.COLOR_BGR2GRAY, 4: cv2.COLOR_BGRA2GRAY}
