"""IP Webcam over HTTP: the MJPEG `/video` stream and `/shot.jpg` polling, with reconnects.

A frame's capture time is its arrival less the camera's known `latency_s`, unless the camera
stamps it: an `X-Timestamp` header (on a stream part or a shot, in seconds) on the server's own
clock, at most `MAX_STAMP_AGE_S` before arrival, is taken as the capture time (arena's simulated
cameras send it; a stamp on any other clock, as from mjpg-streamer's wall clock, fails that check
and arrival less `latency_s` is used). The arrival is when the kernel received the data that
completed the frame (arena.vision.arrivals), or, where that is not known, when it was parsed.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator, Callable
from urllib.parse import urlsplit, urlunsplit

import aiohttp

from arena.model.backoff import Backoff
from arena.vision.arrivals import ArrivalSockets
from arena.vision.frames import Frame, FrameSource, SourceStatus, checked_latency
from arena.vision.mjpeg import (
    SOI,
    MjpegError,
    MultipartJpegParser,
    boundary_from_content_type,
    part_timestamp,
)

# A stream that sends nothing for this long is dead (Wi-Fi gone, phone asleep).
READ_TIMEOUT_S = 3.0
CONNECT_TIMEOUT_S = 3.0
MAX_SHOT_BYTES = 16 * 1024 * 1024
MAX_STAMP_AGE_S = 1.0
# aiohttp stops reading a response once this much waits unread (twice this): at its default of
# 64 KiB a 1080p frame (200-500 kB) came in several reads, each a pause, a loop turn and a
# resume; at 1 MiB a frame arrives in one or two reads.
READ_BUFFER_BYTES = 1024 * 1024
_NETWORK_ERRORS = (aiohttp.ClientError, TimeoutError, OSError, MjpegError, ValueError)


class HttpStatusError(MjpegError):
    """The camera answered, but not with 200."""


def plain_reason(error: BaseException | str) -> str:
    """Why a phone's video stopped, in words for a player (the raw error is for the operator)."""
    if isinstance(error, str):  # the stream's own end: the app stopped or the phone slept
        return "the phone stopped its video stream"
    if isinstance(error, aiohttp.ClientConnectorError | ConnectionRefusedError):
        return "the phone cannot be reached: is IP Webcam running, on the arena's Wi-Fi?"
    if isinstance(error, TimeoutError):
        return "the phone stopped sending video (Wi-Fi or battery?)"
    if isinstance(error, aiohttp.ClientPayloadError | aiohttp.ServerDisconnectedError):
        return "the phone closed the video stream"
    if isinstance(error, HttpStatusError):
        return "the phone's camera app refused the video"
    if isinstance(error, ValueError):  # MjpegError: a stream or shot that is not JPEG video
        return "the phone sent video that cannot be read"
    return "the phone's video stopped"


def shot_url(url: str) -> str:
    """The `/shot.jpg` URL of an IP Webcam base or `/video` URL (other paths are kept)."""
    parts = urlsplit(url)
    path = parts.path.rstrip("/")
    if path in ("", "/video"):
        path = "/shot.jpg"
    return urlunsplit((parts.scheme, parts.netloc, path, parts.query, ""))


class _HttpSource(FrameSource):
    """Shared session handling and backoff of the HTTP sources."""

    def __init__(
        self,
        url: str,
        read_timeout: float = READ_TIMEOUT_S,
        backoff: Backoff | None = None,
        clock: Callable[[], float] = time.monotonic,
        latency_s: float = 0.0,
    ) -> None:
        """Create a source for `url`; `clock` stamps arrivals, an unstamped frame's capture time
        is its arrival less `latency_s`."""
        super().__init__(url)
        self.url = url
        self.read_timeout = read_timeout
        self.backoff = backoff or Backoff()
        self.clock = clock
        self.latency_s = checked_latency(latency_s)
        self._seq = 0
        # The kernel's receive times are on time.monotonic's clock: with another clock, the
        # frames are stamped when parsed.
        self._sockets = ArrivalSockets() if clock is time.monotonic else None

    def _session(self) -> aiohttp.ClientSession:
        """An HTTP session with connect and per-read timeouts (no total timeout)."""
        timeout = aiohttp.ClientTimeout(
            total=None, sock_connect=CONNECT_TIMEOUT_S, sock_read=self.read_timeout
        )
        return aiohttp.ClientSession(
            timeout=timeout,
            auto_decompress=False,
            read_bufsize=READ_BUFFER_BYTES,
            connector=None if self._sockets is None else self._sockets.connector(),
        )

    def _arrival(self) -> float | None:
        """When the data just read arrived (the kernel's stamp of its last packet), if known."""
        return None if self._sockets is None else self._sockets.arrival()

    def _frame(self, data: bytes, stamp: float | None, arrival: float | None) -> Frame:
        """A frame of `data`, numbered, stamped with the camera's `stamp` if plausible, else
        with its arrival (now, unless known) less the camera's latency."""
        self._seq += 1
        now = self.clock()
        if stamp is not None and 0.0 <= now - stamp <= MAX_STAMP_AGE_S:
            return Frame(seq=self._seq, t=stamp, data=data, stamped=True)
        # A known arrival is never ahead of now (arena.vision.arrivals keeps it so).
        arrival = now if arrival is None else arrival
        return Frame(seq=self._seq, t=arrival - self.latency_s, data=data)

    async def _retry_later(self, error: BaseException | str) -> None:
        """Go offline with `error`, then wait out the next backoff delay."""
        text = error if isinstance(error, str) else (str(error) or type(error).__name__)
        self._offline(text, plain_reason(error))
        self.reconnects += 1
        await asyncio.sleep(self.backoff.next_delay())


class MjpegSource(_HttpSource):
    """Reads `multipart/x-mixed-replace` JPEG parts; reconnects with backoff when it drops."""

    def __init__(self, url: str, **kwargs) -> None:
        """Create a source for the MJPEG stream at `url`."""
        super().__init__(url, **kwargs)
        self.bad_parts = 0

    async def frames(self) -> AsyncIterator[Frame]:
        """Yield each complete JPEG part as a frame, forever."""
        async with self._session() as session:
            while True:
                try:
                    async with session.get(self.url) as response:
                        if response.status != 200:
                            raise HttpStatusError(f"HTTP {response.status} {response.reason}")
                        content_type = response.headers.get("Content-Type", "")
                        parser = MultipartJpegParser(boundary_from_content_type(content_type))
                        counted = 0  # bad parts counted as they happen, not when the stream ends
                        async for chunk in response.content.iter_any():
                            # Taken before the parts are handed on: another read may come
                            # while the consumer awaits.
                            arrival = self._arrival()
                            parts = parser.feed_parts(chunk)
                            self.bad_parts += parser.bad_parts - counted
                            counted = parser.bad_parts
                            for part in parts:
                                self.backoff.reset()
                                self._streaming()
                                yield self._frame(part.data, part.timestamp, arrival)
                    await self._retry_later("stream ended")
                except _NETWORK_ERRORS as err:
                    await self._retry_later(err)


class ShotSource(_HttpSource):
    """Polls `/shot.jpg` (the fallback when the stream misbehaves), at most `fps` a second."""

    def __init__(self, url: str, fps: float | None = None, **kwargs) -> None:
        """Create a poller for the still-image URL belonging to `url`."""
        super().__init__(shot_url(url), **kwargs)
        self.fps = fps

    async def frames(self) -> AsyncIterator[Frame]:
        """Yield one frame per successful request, forever."""
        period = 1.0 / self.fps if self.fps else 0.0
        async with self._session() as session:
            next_due = time.monotonic()
            while True:
                try:
                    data, stamp = await self._fetch(session)
                    arrival = self._arrival()
                except _NETWORK_ERRORS as err:
                    await self._retry_later(err)
                    next_due = time.monotonic()
                    continue
                self.backoff.reset()
                self._streaming()
                yield self._frame(data, stamp, arrival)
                next_due += period
                delay = next_due - time.monotonic()
                if delay > 0:
                    await asyncio.sleep(delay)
                else:
                    next_due = time.monotonic()

    async def _fetch(self, session: aiohttp.ClientSession) -> tuple[bytes, float | None]:
        """One still image, checked to be a JPEG of bounded size, and its `X-Timestamp`."""
        async with session.get(self.url) as response:
            if response.status != 200:
                raise HttpStatusError(f"HTTP {response.status} {response.reason}")
            if (response.content_length or 0) > MAX_SHOT_BYTES:
                raise MjpegError(f"shot of {response.content_length} bytes is too large")
            chunks, size = [], 0
            async for chunk in response.content.iter_any():
                size += len(chunk)
                if size > MAX_SHOT_BYTES:
                    raise MjpegError(f"shot larger than {MAX_SHOT_BYTES} bytes")
                chunks.append(chunk)
            data = b"".join(chunks)
            if not data.startswith(SOI):
                raise MjpegError("response is not a JPEG image")
            stamp = response.headers.get("X-Timestamp")
            return data, None if stamp is None else part_timestamp(stamp)


__all__ = [
    "HttpStatusError",
    "MjpegSource",
    "ShotSource",
    "SourceStatus",
    "plain_reason",
    "shot_url",
]
