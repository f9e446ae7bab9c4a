"""The multipart MJPEG parser on crafted byte streams: lengths, dashes, split reads, garbage."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from arena.vision.mjpeg import (
    MjpegError,
    MultipartJpegParser,
    boundary_from_content_type,
    jpeg_end,
    jpeg_size,
    part_timestamp,
)


def _jpeg(value: int, size: int = 32) -> bytes:
    """A real JPEG of a noisy square, distinct per `value`."""
    rng = np.random.default_rng(value)
    image = rng.integers(0, 255, (size, size, 3), dtype=np.uint8)
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 80])
    assert ok
    return data.tobytes()


def _with_thumbnail(jpeg: bytes) -> bytes:
    """The JPEG with an APP1 segment holding a complete embedded JPEG (like an EXIF thumbnail)."""
    thumb = _jpeg(99, 8)
    payload = b"Exif\x00\x00" + thumb
    segment = b"\xff\xe1" + (len(payload) + 2).to_bytes(2, "big") + payload
    return jpeg[:2] + segment + jpeg[2:]


def _part(jpeg: bytes, boundary: str = "--myboundary", length: bool = True) -> bytes:
    headers = f"{boundary}\r\nContent-Type: image/jpeg\r\n"
    if length:
        headers += f"Content-Length: {len(jpeg)}\r\n"
    return headers.encode() + b"\r\n" + jpeg + b"\r\n"


FRAMES = [_jpeg(i) for i in range(4)]


def _feed_in_chunks(parser: MultipartJpegParser, stream: bytes, chunk: int) -> list[bytes]:
    out: list[bytes] = []
    for i in range(0, len(stream), chunk):
        out += parser.feed(stream[i : i + chunk])
    return out


@pytest.mark.parametrize("length", [True, False])
@pytest.mark.parametrize("chunk", [1, 7, 100, 1 << 20])
def test_parts_come_out_whole_in_any_split(length: bool, chunk: int) -> None:
    stream = b"".join(_part(f, length=length) for f in FRAMES)
    parser = MultipartJpegParser("myboundary")
    assert _feed_in_chunks(parser, stream, chunk) == FRAMES
    assert parser.stats().parts == 4
    assert parser.stats().bad_parts == 0


@pytest.mark.parametrize(
    ("declared", "on_wire"),
    [
        ("myboundary", "--myboundary"),
        ("--myboundary", "--myboundary"),
        ("myboundary", "myboundary"),
    ],
)
def test_boundary_with_or_without_dashes(declared: str, on_wire: str) -> None:
    parser = MultipartJpegParser(declared)
    stream = b"".join(_part(f, boundary=on_wire) for f in FRAMES)
    assert parser.feed(stream) == FRAMES


def test_lf_only_line_endings() -> None:
    stream = b"".join(
        b"--b\nContent-Type: image/jpeg\nContent-Length: %d\n\n" % len(f) + f + b"\n"
        for f in FRAMES
    )
    assert MultipartJpegParser("b").feed(stream) == FRAMES


def test_eoi_inside_a_thumbnail_does_not_end_an_unsized_part() -> None:
    frame = _with_thumbnail(FRAMES[0])
    parser = MultipartJpegParser("myboundary")
    out = _feed_in_chunks(parser, _part(frame, length=False) + _part(FRAMES[1], length=False), 5)
    assert out == [frame, FRAMES[1]]
    assert cv2.imdecode(np.frombuffer(out[0], np.uint8), cv2.IMREAD_COLOR) is not None


def test_garbage_before_and_between_parts_is_skipped_and_counted() -> None:
    garbage = b"HTTP noise \xff\x00 not a boundary\r\n"
    stream = garbage + _part(FRAMES[0]) + garbage + _part(FRAMES[1], length=False)
    parser = MultipartJpegParser("myboundary")
    assert _feed_in_chunks(parser, stream, 3) == FRAMES[:2]
    assert parser.stats().skipped_bytes >= len(garbage)


def test_truncated_unsized_part_is_dropped_and_the_next_one_kept() -> None:
    cut = _part(FRAMES[0][: len(FRAMES[0]) // 2], length=False)
    parser = MultipartJpegParser("myboundary")
    out = _feed_in_chunks(parser, cut + _part(FRAMES[1], length=False), 11)
    assert out == [FRAMES[1]]
    assert parser.stats().bad_parts == 1


@pytest.mark.parametrize("value", ["abc", "-5", "0", str(1 << 40)])
def test_bad_content_length_drops_the_part(value: str) -> None:
    bad = b"--myboundary\r\nContent-Length: " + value.encode() + b"\r\n\r\n" + FRAMES[0] + b"\r\n"
    parser = MultipartJpegParser("myboundary")
    assert parser.feed(bad + _part(FRAMES[1])) == [FRAMES[1]]
    assert parser.stats().bad_parts == 1


def test_sized_part_that_is_not_a_jpeg_is_counted_bad() -> None:
    parser = MultipartJpegParser("myboundary")
    assert parser.feed(_part(b"<html>oops</html>") + _part(FRAMES[2])) == [FRAMES[2]]
    assert parser.stats().bad_parts == 1


def test_pure_garbage_stays_bounded() -> None:
    parser = MultipartJpegParser("myboundary")
    for _ in range(200):
        assert parser.feed(b"x" * 10_000) == []
    assert len(parser._buffer) < 100
    assert parser.stats().skipped_bytes > 1_900_000


def test_boundary_from_content_type() -> None:
    assert boundary_from_content_type("multipart/x-mixed-replace; boundary=Ba4o") == "Ba4o"
    assert boundary_from_content_type('multipart/x-mixed-replace;boundary="--xyz"') == "xyz"
    with pytest.raises(MjpegError, match="not a multipart"):
        boundary_from_content_type("image/jpeg")
    with pytest.raises(MjpegError, match="no boundary"):
        boundary_from_content_type("multipart/x-mixed-replace")


def test_jpeg_end_rejects_non_jpeg_and_waits_for_more() -> None:
    frame = FRAMES[3]
    assert jpeg_end(frame, 0) == len(frame)
    assert jpeg_end(frame[:-1], 0) is None
    with pytest.raises(MjpegError):
        jpeg_end(b"\xff\xd8ABCDEFGH", 0)


def test_jpeg_size_reads_the_frame_header() -> None:
    jpeg = cv2.imencode(".jpg", np.zeros((37, 91, 3), np.uint8))[1].tobytes()
    assert jpeg_size(jpeg) == (91, 37)
    progressive = cv2.imencode(
        ".jpg", np.zeros((20, 30), np.uint8), [cv2.IMWRITE_JPEG_PROGRESSIVE, 1]
    )
    assert jpeg_size(progressive[1].tobytes()) == (30, 20)
    assert jpeg_size(_with_thumbnail(_jpeg(1, 40))) == (40, 40)  # past an APP1 with a JPEG inside


@pytest.mark.parametrize(
    "data",
    [
        b"",
        b"\xff\xd8",
        b"not a jpeg",
        b"\xff\xd8\xff\xd9",
        b"\xff\xd8\xff\xe0\x00\x01",
        b"\xff\xd8\xff\xe0\x00\x10JFIF\x00\x01garbage-garbage",
    ],
    ids=["empty", "soi only", "text", "no frame header", "bad length", "garbage segment"],
)
def test_jpeg_size_is_none_for_what_is_not_a_sized_jpeg(data: bytes) -> None:
    assert jpeg_size(data) is None
    assert jpeg_size(_jpeg(2)[:30]) is None  # cut before its frame header


def test_parts_carry_their_x_timestamp_header_and_a_bad_one_is_none() -> None:
    stream = (
        b"".join(
            f"--myboundary\r\nX-Timestamp: {stamp}\r\nContent-Length: {len(j)}\r\n\r\n".encode()
            + j
            + b"\r\n"
            for stamp, j in zip(("12.500001", "nan", "-3", "soon"), FRAMES, strict=True)
        )
        + _part(FRAMES[0], length=False)
        + b"--myboundary\r\n"
    )
    parts = MultipartJpegParser("myboundary").feed_parts(stream)
    assert [p.data for p in parts] == [*FRAMES, FRAMES[0]]
    assert [p.timestamp for p in parts] == [12.500001, None, None, None, None]
    assert part_timestamp(" 1712345678.000001 ") == 1712345678.000001
    assert part_timestamp("1e999") is None and part_timestamp("9" * 5000) is not None
