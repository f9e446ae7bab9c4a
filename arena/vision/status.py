"""What a camera is doing: one enum value plus a free-text detail (`/api/cameras`)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

# A live camera connected but silent this long is stalled: a phone whose camera froze, or Wi-Fi
# that holds the connection open and delivers nothing, looks like this until the read timeout
# (3 s) calls it offline. Reports come every 0.5 s, so the console and /state say "stalled"
# at most 1.5 s after the last frame and never show a silent camera as "ok".
STALL_AFTER_S = 1.0


class CameraStatus(StrEnum):
    """A camera's (or one frame's) state; the detail next to it says which marker, why, how far."""

    CONNECTING = "connecting"
    OFFLINE = "offline"
    ENDED = "ended"  # a file source played to its end
    SOURCE_ERROR = "source error"  # detail: why the source cannot open at all
    BAD_STREAM = "bad stream"  # detail: unusable stream parts since the last frame
    WAITING_FOR_MARKERS = "waiting for floor markers"  # detail: "origin marker 10 of DICT_…"
    LOCKING = "locking world frame"  # detail: good frames gathered, "2/10"
    STALLED = "stalled"  # connected, but no frame for STALL_AFTER_S; detail: for how long
    OK = "ok"
    CORRUPT_FRAME = "corrupt frame"
    WRONG_FRAME_SIZE = "wrong frame size"  # detail: the size against the calibration's
    UNSUPPORTED_IMAGE = "unsupported image"  # detail: its type or channel count
    NOT_CALIBRATED = "not calibrated"  # no cameras.calibration: nothing is read or located


def status_text(status: CameraStatus, detail: str = "") -> str:
    """One line for people: "waiting for floor markers: origin marker 10"."""
    return f"{status.value}: {detail}" if detail else status.value


@dataclass(frozen=True, slots=True)
class CameraFacts:
    """What a camera task knows when it reports: the inputs of `camera_status`."""

    source_error: str  # why the source cannot open at all ("" when it can)
    finished: bool  # a file source played to its end
    source_status: str  # arena.vision.frames.SourceStatus
    live: bool  # a camera (frames keep coming), not a file
    last: tuple[CameraStatus, str] | None  # the newest processed frame's status and detail
    unusable_parts: int  # stream parts dropped since a frame last got through
    processing: bool  # frames were processed within the last second
    since_frame_s: float | None  # since the newest frame arrived (None: none yet)


def camera_status(facts: CameraFacts) -> tuple[CameraStatus, str]:
    """The status and detail to show for a camera now (the newest frame's, unless it is stale)."""
    if facts.source_error:
        return CameraStatus.SOURCE_ERROR, facts.source_error
    if facts.finished:
        return CameraStatus.ENDED, ""
    if facts.source_status == "offline":
        return CameraStatus.OFFLINE, ""
    if facts.source_status == "connecting":
        return CameraStatus.CONNECTING, ""
    streaming = facts.source_status == "streaming"
    if streaming and facts.unusable_parts > 0 and not facts.processing:
        # Connected, but only garbage arrives: the last frame's status would be stale.
        return (
            CameraStatus.BAD_STREAM,
            f"{facts.unusable_parts} unusable parts since the last frame",
        )
    if facts.last is None:
        return CameraStatus.CONNECTING, ""
    silent = facts.since_frame_s
    if streaming and facts.live and silent is not None and silent > STALL_AFTER_S:
        return CameraStatus.STALLED, f"no frame for {silent:.1f} s"
    return facts.last
