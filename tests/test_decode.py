"""Grayscale decoding of encoded frames (arena.vision.frames.gray_from_bytes) against OpenCV's."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from arena.vision.frames import gray_from_bytes
from arena.vision.mjpeg import jpeg_has_exif


def _image(height: int = 48, width: int = 80) -> np.ndarray:
    """A noisy colour picture with an edge, different in every channel."""
    rng = np.random.default_rng(4)
    image = rng.integers(0, 255, (height, width, 3), dtype=np.uint8)
    image[:, width // 2 :] //= 3
    return image


def _encode(image: np.ndarray, *params: int, ext: str = ".jpg") -> bytes:
    ok, data = cv2.imencode(ext, image, list(params))
    assert ok
    return data.tobytes()


def _with_orientation(jpeg: bytes, orientation: int) -> bytes:
    """The JPEG with an Exif block whose only entry is the orientation tag (0x0112)."""
    entry = b"\x01\x12\x00\x03\x00\x00\x00\x01" + orientation.to_bytes(2, "big") + b"\x00\x00"
    tiff = b"MM\x00*\x00\x00\x00\x08" + b"\x00\x01" + entry + b"\x00\x00\x00\x00"
    payload = b"Exif\x00\x00" + tiff
    return jpeg[:2] + b"\xff\xe1" + (len(payload) + 2).to_bytes(2, "big") + payload + jpeg[2:]


@pytest.mark.parametrize(
    "params",
    [
        (cv2.IMWRITE_JPEG_QUALITY, 70),  # 4:2:0 colour, what phones stream
        (cv2.IMWRITE_JPEG_QUALITY, 95, cv2.IMWRITE_JPEG_SAMPLING_FACTOR, 0x111111),  # 4:4:4
        (cv2.IMWRITE_JPEG_PROGRESSIVE, 1),
    ],
    ids=["420", "444", "progressive"],
)
def test_jpeg_pixels_are_opencvs(params: tuple[int, ...]) -> None:
    data = _encode(_image(), *params)
    expected = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    gray = gray_from_bytes(data)
    assert gray is not None and gray.shape == (48, 80) and gray.dtype == np.uint8
    np.testing.assert_array_equal(gray, expected)


def test_grey_jpeg_and_png_decode() -> None:
    grey = cv2.cvtColor(_image(), cv2.COLOR_BGR2GRAY)
    np.testing.assert_array_equal(gray_from_bytes(_encode(grey, ext=".png")), grey)
    decoded = gray_from_bytes(_encode(grey, cv2.IMWRITE_JPEG_QUALITY, 90))
    assert decoded is not None and decoded.shape == grey.shape


def test_an_exif_orientation_turns_the_image_as_opencv_does() -> None:
    data = _with_orientation(_encode(_image(), cv2.IMWRITE_JPEG_QUALITY, 90), 6)  # 90° clockwise
    assert jpeg_has_exif(data) and not jpeg_has_exif(_encode(_image()))
    gray = gray_from_bytes(data)
    assert gray is not None and gray.shape == (80, 48)
    np.testing.assert_array_equal(
        gray, cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    )


def test_broken_jpegs_give_none() -> None:
    data = _encode(_image())
    scan = data.index(b"\xff\xda")
    for bad in (
        data[: len(data) // 2],  # truncated: no end marker
        data[:scan] + b"\xff\xd9",  # a header and no image data
        b"\xff\xd8" + b"\x00" * 100 + b"\xff\xd9",  # no header
    ):
        assert gray_from_bytes(bad) is None
