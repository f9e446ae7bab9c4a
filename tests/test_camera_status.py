"""What a camera's status says: the newest frame's, unless the camera went silent or broke."""

from __future__ import annotations

import dataclasses

import pytest

from arena.vision.status import STALL_AFTER_S, CameraFacts, CameraStatus, camera_status

STREAMING_OK = CameraFacts(
    source_error="",
    finished=False,
    source_status="streaming",
    live=True,
    last=(CameraStatus.OK, ""),
    unusable_parts=0,
    processing=True,
    since_frame_s=0.03,
)


def status_of(**changes: object) -> tuple[CameraStatus, str]:
    return camera_status(dataclasses.replace(STREAMING_OK, **changes))  # type: ignore[arg-type]


def test_a_streaming_camera_shows_its_newest_frames_status() -> None:
    assert status_of() == (CameraStatus.OK, "")
    assert status_of(last=(CameraStatus.LOCKING, "3/10")) == (CameraStatus.LOCKING, "3/10")


def test_a_silent_live_camera_is_stalled_after_the_limit_never_ok() -> None:
    assert status_of(since_frame_s=STALL_AFTER_S - 0.01)[0] == CameraStatus.OK
    status, detail = status_of(since_frame_s=STALL_AFTER_S + 0.25, processing=False)
    assert status == CameraStatus.STALLED
    assert detail == f"no frame for {STALL_AFTER_S + 0.25:.1f} s"
    # Whatever the last frame said (waiting for markers, locking), silence wins.
    last = (CameraStatus.WAITING_FOR_MARKERS, "origin marker 10")
    assert status_of(last=last, since_frame_s=5.0)[0] == CameraStatus.STALLED


def test_a_file_source_paused_by_a_slow_reader_is_not_stalled() -> None:
    assert status_of(live=False, since_frame_s=30.0) == (CameraStatus.OK, "")


@pytest.mark.parametrize(
    ("changes", "expected"),
    [
        ({"source_error": "no such file"}, (CameraStatus.SOURCE_ERROR, "no such file")),
        ({"finished": True, "since_frame_s": 9.0}, (CameraStatus.ENDED, "")),
        ({"source_status": "offline", "since_frame_s": 9.0}, (CameraStatus.OFFLINE, "")),
        ({"source_status": "connecting", "last": None}, (CameraStatus.CONNECTING, "")),
        ({"last": None, "since_frame_s": 0.1}, (CameraStatus.CONNECTING, "")),
        (
            {"unusable_parts": 4, "processing": False, "since_frame_s": 5.0},
            (CameraStatus.BAD_STREAM, "4 unusable parts since the last frame"),
        ),
    ],
)
def test_what_outranks_the_newest_frame(
    changes: dict[str, object], expected: tuple[CameraStatus, str]
) -> None:
    assert status_of(**changes) == expected
