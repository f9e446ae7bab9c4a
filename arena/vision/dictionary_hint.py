"""Which other dictionary the markers in view belong to, when the configured one sees none.

Markers printed from another dictionary than `markers.dictionary` are not detected at all, so a
camera waiting for its markers would only ever say that it waits. While it waits, every
PROBE_EVERY-th frame is searched (at half size) with the dictionaries people print from, and the
status detail names the one whose markers are in view.
"""

from __future__ import annotations

import cv2
import numpy as np

from arena.model.dictionaries import get_dictionary

# The dictionaries the seeds and OpenCV's tutorials print from, most likely first.
CANDIDATES = (
    "DICT_3X3_32",  # seed 001's generator
    "ARENA_3X3_32",
    "DICT_4X4_1000",
    "DICT_5X5_1000",
    "DICT_6X6_1000",
    "DICT_7X7_1000",
    "DICT_ARUCO_ORIGINAL",
    "DICT_APRILTAG_36h11",
)
# One probe every this many waiting frames (about a second at 30 fps): ~10 ms per dictionary.
PROBE_EVERY = 30
_SHOWN_IDS = 6


class DictionaryHint:
    """Probes the waiting frames; `text` is the latest finding ("" when nothing was found)."""

    def __init__(self, configured: str) -> None:
        """Probe every candidate but the `configured` dictionary."""
        self._configured = configured
        # Built at the first probe: generating the extended dictionaries costs 30 ms of every
        # camera's start, and most cameras never wait for their markers.
        self._detectors: list[tuple[str, cv2.aruco.ArucoDetector]] | None = None
        self._waiting = 0
        self.text = ""

    def reset(self) -> None:
        """The markers were found (or a refresh): forget the finding."""
        self._waiting = 0
        self.text = ""

    def waiting(self, gray: np.ndarray, seen: int) -> str:
        """Count one more frame without the markers; probe when due. Returns `text`.

        `seen`: markers of the configured dictionary in the frame (unknown ids): another
        dictionary is named only when it finds more (small codes turn up inside bigger markers).
        """
        self._waiting += 1
        if self._waiting % PROBE_EVERY != 1:
            return self.text
        size = (gray.shape[1] // 2, gray.shape[0] // 2)
        half = cv2.resize(gray, size, interpolation=cv2.INTER_AREA)
        best: tuple[str, list[int]] | None = None
        if self._detectors is None:
            self._detectors = [
                (name, cv2.aruco.ArucoDetector(get_dictionary(name)))
                for name in CANDIDATES
                if name != self._configured
            ]
        for name, detector in self._detectors:
            _, ids, _ = detector.detectMarkers(half)
            found = sorted({int(i) for i in ids.ravel()}) if ids is not None else []
            if len(found) > seen and (best is None or len(found) > len(best[1])):
                best = (name, found)
        if best is None:
            self.text = ""
        else:
            name, found = best
            shown = ", ".join(str(i) for i in found[:_SHOWN_IDS]) + (
                ", …" if len(found) > _SHOWN_IDS else ""
            )
            self.text = f"the camera sees {name} markers (ids {shown}): check markers.dictionary"
        return self.text
