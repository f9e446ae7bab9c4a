"""What a camera is doing: one enum value plus a free-text detail (`/api/cameras`)."""

from __future__ import annotations

from enum import StrEnum


class CameraStatus(StrEnum):
    """A camera's (or one frame's) state; the detail next to it says which marker, why, how far."""

    CONNECTING = "connecting"
    OFFLINE = "offline"
    ENDED = "ended"  # a file source played to its end
    SOURCE_ERROR = "source error"  # detail: why the source cannot open at all
    BAD_STREAM = "bad stream"  # detail: unusable stream parts since the last frame
    WAITING_FOR_MARKERS = "waiting for floor markers"  # detail: "origin marker 10", ...
    LOCKING = "locking world frame"  # detail: good frames gathered, "2/10"
    OK = "ok"
    CORRUPT_FRAME = "corrupt frame"
    WRONG_FRAME_SIZE = "wrong frame size"  # detail: the size against the calibration's
    UNSUPPORTED_IMAGE = "unsupported image"  # detail: its type or channel count


def status_text(status: CameraStatus, detail: str = "") -> str:
    """One line for people: "waiting for floor markers: origin marker 10"."""
    return f"{status.value}: {detail}" if detail else status.value
