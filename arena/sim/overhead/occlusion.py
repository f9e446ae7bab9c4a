"""Covering a robot's marker in a rendered frame (a hand over it), for occlusion tests and benches."""

from __future__ import annotations

import math

import cv2
import numpy as np

from arena.vision.camera_model import CameraModel


def cover_marker(
    jpeg: bytes,
    x: float,
    y: float,
    height_m: float,
    model: CameraModel,
    rvec: np.ndarray,
    tvec: np.ndarray,
    radius_m: float = 0.1,
    quality: int = 90,
) -> bytes:
    """The JPEG with a grey disc of `radius_m` drawn over the world point (x, y, height_m)."""
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError("not a decodable JPEG")
    ring = np.array(
        [
            (x + radius_m * math.cos(a), y + radius_m * math.sin(a), height_m)
            for a in np.linspace(0.0, math.tau, 32, endpoint=False)
        ]
    )
    pixels, _ = cv2.projectPoints(ring, rvec, tvec, model.matrix, model.dist)
    cv2.fillPoly(image, [pixels.reshape(-1, 2).astype(np.int32)], (110, 110, 110))
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return data.tobytes()
