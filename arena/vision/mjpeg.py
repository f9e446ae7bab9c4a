"""Incremental parser for `multipart/x-mixed-replace` MJPEG streams (IP Webcam and friends)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

SOI = b"\xff\xd8"
EOI = b"\xff\xd9"
# A part larger than this is not a camera frame; it is dropped instead of buffered forever.
MAX_PART_BYTES = 16 * 1024 * 1024
MAX_HEADER_BYTES = 8 * 1024


class MjpegError(ValueError):
    """The stream's Content-Type or framing cannot be used."""


def boundary_from_content_type(content_type: str) -> str:
    """The boundary token of a multipart Content-Type header, without leading dashes."""
    kind, _, params = content_type.partition(";")
    if not kind.strip().lower().startswith("multipart/"):
        raise MjpegError(f"not a multipart stream: Content-Type {content_type!r}")
    for param in params.split(";"):
        name, _, value = param.strip().partition("=")
        if name.strip().lower() == "boundary":
            token = value.strip().strip('"').lstrip("-")
            if token:
                return token
    raise MjpegError(f"no boundary in Content-Type {content_type!r}")


def jpeg_end(data: bytes | bytearray, start: int, resume: int = 0) -> int | None:
    """Index just past the EOI of the JPEG whose SOI is at `start`, or None when incomplete.

    Walks the marker segments (so an EOI inside an EXIF thumbnail does not end the image) and,
    after start-of-scan, looks for the first EOI in the entropy-coded data, where 0xFF bytes
    are stuffed and cannot fake a marker. `resume` lets a caller skip already scanned bytes.
    Raises MjpegError when the bytes are not a JPEG.
    """
    pos = start + 2
    size = len(data)
    while True:
        if pos + 4 > size:
            return None
        if data[pos] != 0xFF:
            raise MjpegError(f"bad JPEG marker at byte {pos - start}")
        marker = data[pos + 1]
        if marker == 0xFF:  # fill byte
            pos += 1
            continue
        if marker == 0xD9:
            return pos + 2
        if 0xD0 <= marker <= 0xD7 or marker == 0x01:  # parameterless markers
            pos += 2
            continue
        length = (data[pos + 2] << 8) | data[pos + 3]
        if length < 2:
            raise MjpegError(f"bad JPEG segment length at byte {pos - start}")
        pos += 2 + length
        if marker == 0xDA:  # start of scan: entropy-coded data follows
            break
    found = data.find(EOI, max(pos, resume))
    return None if found < 0 else found + 2


# Start-of-frame markers (baseline, progressive, lossless, arithmetic): they carry the image size.
_SOF_MARKERS = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}


def _header_segments(data: bytes | bytearray) -> Iterator[tuple[int, int, int]]:
    """(marker, position, length) of a JPEG's segments before its image data; ends at the
    first scan, at the end of the image or of the bytes, and at bytes that are no JPEG."""
    if not data.startswith(SOI):
        return
    pos, size = 2, len(data)
    while pos + 4 <= size:
        if data[pos] != 0xFF:
            return
        marker = data[pos + 1]
        if marker == 0xFF:  # fill byte
            pos += 1
            continue
        if 0xD0 <= marker <= 0xD7 or marker == 0x01:
            pos += 2
            continue
        if marker in (0xD9, 0xDA):  # image end or scan data
            return
        length = (data[pos + 2] << 8) | data[pos + 3]
        if length < 2:
            return
        yield marker, pos, length
        pos += 2 + length


def jpeg_size(data: bytes | bytearray) -> tuple[int, int] | None:
    """(width, height) from a JPEG's start-of-frame header without decoding it; None when the
    bytes are not a JPEG or end before the header."""
    for marker, pos, length in _header_segments(data):
        if marker in _SOF_MARKERS:
            if length < 7 or pos + 9 > len(data):
                return None
            height = (data[pos + 5] << 8) | data[pos + 6]
            width = (data[pos + 7] << 8) | data[pos + 8]
            return (width, height) if width and height else None
    return None


def jpeg_has_exif(data: bytes | bytearray) -> bool:
    """Whether a JPEG's header holds an Exif block (which may turn the image: OpenCV's decoder
    applies its orientation)."""
    return any(
        marker == 0xE1 and data[pos + 4 : pos + 10] == b"Exif\x00\x00"
        for marker, pos, _ in _header_segments(data)
    )


@dataclass(frozen=True, slots=True)
class MjpegPart:
    """One JPEG part and its `X-Timestamp` header (seconds, the camera's clock), if it had one."""

    data: bytes
    timestamp: float | None = None


def part_timestamp(value: str) -> float | None:
    """An `X-Timestamp` header's seconds (mjpg-streamer writes "sec.usec"); None if unusable."""
    try:
        seconds = float(value.strip()[:32])
    except ValueError:
        return None
    return seconds if math.isfinite(seconds) and seconds >= 0 else None


@dataclass(frozen=True, slots=True)
class ParserStats:
    """Counters of one parser: good parts, dropped parts and skipped garbage bytes."""

    parts: int
    bad_parts: int
    skipped_bytes: int


class MultipartJpegParser:
    """Feed raw stream bytes in any split; get back each complete JPEG part.

    Parts are framed by Content-Length when the part has one; otherwise the JPEG itself is
    delimited by its start/end markers. The boundary line may carry the RFC's two leading
    dashes or not (some servers put them into the declared boundary, some omit them).
    """

    def __init__(self, boundary: str) -> None:
        """Create a parser for parts separated by `boundary` (dashes optional)."""
        token = boundary.lstrip("-").encode("latin-1")
        if not token:
            raise MjpegError("empty multipart boundary")
        self._token = token
        self._buffer = bytearray()
        self._state = "boundary"
        self._length: int | None = None
        self._timestamp: float | None = None
        self._scan_resume = 0
        self.parts = 0
        self.bad_parts = 0
        self.skipped_bytes = 0

    def stats(self) -> ParserStats:
        """A snapshot of the counters."""
        return ParserStats(self.parts, self.bad_parts, self.skipped_bytes)

    def feed(self, data: bytes) -> list[bytes]:
        """Add `data` and return the JPEG payloads completed by it, oldest first."""
        return [part.data for part in self.feed_parts(data)]

    def feed_parts(self, data: bytes) -> list[MjpegPart]:
        """Add `data` and return the parts completed by it, oldest first, with their stamps."""
        self._buffer += data
        frames: list[MjpegPart] = []
        while True:
            if self._state == "boundary":
                progressed = self._seek_boundary()
            elif self._state == "headers":
                progressed = self._read_headers()
            elif self._length is not None:
                progressed = self._read_sized(frames)
            else:
                progressed = self._read_scanned(frames)
            if not progressed:
                return frames

    def _seek_boundary(self) -> bool:
        """Skip to past the next boundary line; False while it is incomplete."""
        at = self._buffer.find(self._token)
        if at < 0:
            # Keep a tail that could be the start of a split boundary; the rest is garbage.
            keep = len(self._token) + 2
            if len(self._buffer) > keep:
                self._skip(len(self._buffer) - keep)
            return False
        line_end = self._buffer.find(b"\n", at + len(self._token))
        if line_end < 0:
            return False
        # Whatever precedes the boundary line (the CRLF ending the previous part, dashes) goes.
        line_start = self._buffer.rfind(b"\n", 0, at) + 1
        if line_start > 0:
            self._skip(line_start)
            line_end -= line_start
        del self._buffer[: line_end + 1]
        self._state = "headers"
        return True

    def _read_headers(self) -> bool:
        """Parse a part's headers up to the blank line; False while incomplete."""
        crlf = self._buffer.find(b"\r\n\r\n")
        lf = self._buffer.find(b"\n\n")
        if self._buffer.startswith(b"\r\n") or self._buffer.startswith(b"\n"):
            end, sep = 0, 2 if self._buffer.startswith(b"\r\n") else 1
        elif crlf >= 0 and (lf < 0 or crlf < lf):
            end, sep = crlf, 4
        elif lf >= 0:
            end, sep = lf, 2
        else:
            if len(self._buffer) > MAX_HEADER_BYTES:
                self._bad_part()
                return True
            return False
        block = bytes(self._buffer[:end]).decode("latin-1")
        del self._buffer[: end + sep]
        self._length = self._timestamp = None
        for line in block.splitlines():
            name, colon, value = line.partition(":")
            if colon and name.strip().lower() == "x-timestamp":
                self._timestamp = part_timestamp(value)
            elif colon and name.strip().lower() == "content-length":
                text = value.strip()
                if not text.isdigit() or not 0 < int(text) <= MAX_PART_BYTES:
                    self._bad_part()
                    return True
                self._length = int(text)
        self._state = "body"
        self._scan_resume = 0
        return True

    def _read_sized(self, frames: list[MjpegPart]) -> bool:
        """Take a part of known Content-Length; False while incomplete."""
        assert self._length is not None
        if len(self._buffer) < self._length:
            return False
        body = bytes(self._buffer[: self._length])
        del self._buffer[: self._length]
        self._state = "boundary"
        if body.startswith(SOI):
            self.parts += 1
            frames.append(MjpegPart(body, self._timestamp))
        else:
            self.bad_parts += 1
        return True

    def _read_scanned(self, frames: list[MjpegPart]) -> bool:
        """Take a part without length by its JPEG start/end markers; False while incomplete."""
        start = self._buffer.find(SOI)
        next_boundary = self._buffer.find(self._token)
        if start < 0 or (0 <= next_boundary < start):
            if next_boundary >= 0 or len(self._buffer) > MAX_PART_BYTES:
                self._bad_part()
                return True
            return False
        try:
            end = jpeg_end(self._buffer, start, self._scan_resume)
        except MjpegError:
            self._bad_part()
            return True
        cut_off = next_boundary > start and (end is None or end > next_boundary)
        if cut_off or (end is None and len(self._buffer) > MAX_PART_BYTES):
            # The image was truncated by the next boundary, or grows without end.
            self._bad_part()
            return True
        if end is None:
            self._scan_resume = max(start, len(self._buffer) - 1)
            return False
        if start:
            self._skip(start)
            end -= start
        frames.append(MjpegPart(bytes(self._buffer[:end]), self._timestamp))
        del self._buffer[:end]
        self.parts += 1
        self._state = "boundary"
        return True

    def _bad_part(self) -> None:
        """Drop the current part and resynchronise on the next boundary."""
        self.bad_parts += 1
        self._state = "boundary"
        self._length = None
        next_boundary = self._buffer.find(self._token)
        if next_boundary < 0:
            self._skip(len(self._buffer))
        else:
            line_start = self._buffer.rfind(b"\n", 0, next_boundary) + 1
            self._skip(line_start)

    def _skip(self, count: int) -> None:
        """Drop `count` leading bytes as garbage."""
        self.skipped_bytes += count
        del self._buffer[:count]
