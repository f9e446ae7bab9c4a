"""The operator's live view of a camera: its newest processed frame with the detected markers,
robot poses and world axes drawn (arena.vision.overlay), as a JPEG."""

from __future__ import annotations

import threading

import cv2
import numpy as np

from arena.vision.frames import Frame
from arena.vision.overlay import draw_overlay
from arena.vision.processor import FrameProcessor

MAX_WIDTH = 960  # the console shows it small; a smaller JPEG is quicker to make and send


class Preview:
    """Renders one camera's newest processed frame on demand; the same frame is rendered once."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._latest: tuple[Frame, object] | None = None
        self._rendered: tuple[int, bytes] | None = None

    def offer(self, frame: Frame, result: object) -> None:
        """The camera processed `frame` into `result` (cheap: only references are kept)."""
        self._latest = (frame, result)

    def jpeg(self, processor: FrameProcessor, quality: int = 75) -> bytes | None:
        """The newest frame drawn on, JPEG-encoded (blocking: call it in a thread); None before
        the first frame or when it cannot be decoded."""
        latest = self._latest
        if latest is None:
            return None
        frame, result = latest
        with self._lock:
            if self._rendered is not None and self._rendered[0] == frame.seq:
                return self._rendered[1]
            image = frame.image
            if image is None:
                image = cv2.imdecode(np.frombuffer(frame.data or b"", np.uint8), cv2.IMREAD_COLOR)
            if image is None:
                return None
            model = processor.camera_model.for_size(image.shape[1], image.shape[0])
            drawn = draw_overlay(image, result, processor.world, model)
            if drawn.shape[1] > MAX_WIDTH:
                scale = MAX_WIDTH / drawn.shape[1]
                drawn = cv2.resize(drawn, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
            ok, encoded = cv2.imencode(".jpg", drawn, [cv2.IMWRITE_JPEG_QUALITY, quality])
            if not ok:
                return None
            self._rendered = (frame.seq, encoded.tobytes())
            return self._rendered[1]
