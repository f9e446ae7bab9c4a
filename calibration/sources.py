"""Still-frame sources for capture: IP Webcam snapshots over HTTP, or a local video device."""

from __future__ import annotations

import asyncio
from typing import TYPE_CHECKING
from urllib.parse import urlsplit

import cv2
import numpy as np

if TYPE_CHECKING:
    import aiohttp

MAX_SNAPSHOT_BYTES = 40 * 1024 * 1024


class FrameError(RuntimeError):
    """One frame could not be fetched or decoded."""


def snapshot_url(source: str, full_resolution: bool = False) -> str:
    """The snapshot URL of an IP Webcam base URL; URLs ending in .jpg are used as they are."""
    parts = urlsplit(source.strip())
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise ValueError(
            f"camera source {source!r}: expected http(s)://host:port or a device index"
        )
    if parts.path.lower().endswith((".jpg", ".jpeg")):
        return source.strip()
    endpoint = "/photo.jpg" if full_resolution else "/shot.jpg"
    return source.strip().rstrip("/") + endpoint


def decode_jpeg(data: bytes) -> np.ndarray:
    """BGR image from encoded bytes; FrameError when it is not an image."""
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise FrameError("response is not a decodable image")
    return image


async def _read_capped(response, url: str) -> bytes:
    """The whole body, refusing anything over MAX_SNAPSHOT_BYTES before it is all buffered."""
    if (response.content_length or 0) > MAX_SNAPSHOT_BYTES:
        raise FrameError(f"{url}: snapshot larger than {MAX_SNAPSHOT_BYTES} bytes")
    chunks: list[bytes] = []
    total = 0
    async for chunk in response.content.iter_chunked(1 << 16):
        total += len(chunk)
        if total > MAX_SNAPSHOT_BYTES:
            raise FrameError(f"{url}: snapshot larger than {MAX_SNAPSHOT_BYTES} bytes")
        chunks.append(chunk)
    return b"".join(chunks)


class HttpSnapshotSource:
    """Fetches one JPEG per `grab()` from an IP Webcam snapshot URL with aiohttp."""

    def __init__(self, url: str, timeout_s: float = 10.0) -> None:
        """Remember the URL; the HTTP session opens in `__aenter__`."""
        self.url = url
        self._timeout_s = timeout_s
        self._session: aiohttp.ClientSession | None = None

    async def __aenter__(self) -> HttpSnapshotSource:
        """Open the HTTP session."""
        import aiohttp

        self._session = aiohttp.ClientSession(timeout=aiohttp.ClientTimeout(total=self._timeout_s))
        return self

    async def __aexit__(self, *_exc) -> None:
        """Close the HTTP session."""
        assert self._session is not None, "not entered"
        await self._session.close()

    async def grab(self) -> np.ndarray:
        """One decoded frame; FrameError on HTTP errors, timeouts, oversize or bad data."""
        import aiohttp

        assert self._session is not None, "not entered"
        try:
            async with self._session.get(self.url) as response:
                if response.status != 200:
                    raise FrameError(f"{self.url}: HTTP {response.status}")
                data = await _read_capped(response, self.url)
        except (aiohttp.ClientError, TimeoutError) as err:
            raise FrameError(f"{self.url}: {type(err).__name__}: {err}") from None
        return await asyncio.to_thread(decode_jpeg, data)


class DeviceSnapshotSource:
    """Reads frames from a local camera (OpenCV device index) in a worker thread."""

    def __init__(self, index: int) -> None:
        """Remember the device index; the device opens in `__aenter__`."""
        self.index = index
        self._capture: cv2.VideoCapture | None = None

    async def __aenter__(self) -> DeviceSnapshotSource:
        """Open the device; FrameError when it does not exist."""
        self._capture = capture = await asyncio.to_thread(lambda: cv2.VideoCapture(self.index))
        if not capture.isOpened():
            raise FrameError(f"video device {self.index} cannot be opened")
        return self

    async def __aexit__(self, *_exc) -> None:
        """Release the device."""
        assert self._capture is not None, "not entered"
        await asyncio.to_thread(self._capture.release)

    async def grab(self) -> np.ndarray:
        """The next frame from the device."""
        assert self._capture is not None, "not entered"
        ok, frame = await asyncio.to_thread(self._capture.read)
        if not ok or frame is None:
            raise FrameError(f"video device {self.index}: no frame")
        return frame
