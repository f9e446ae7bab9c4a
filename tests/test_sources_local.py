"""Local frame sources (folder, video file, device) and choosing a source from its spec."""

from __future__ import annotations

import asyncio
import itertools
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from arena.model.backoff import Backoff
from arena.vision.frames import Frame, LatestFrame, SourceError, SourceStatus, decode_gray
from arena.vision.sources import (
    DeviceSource,
    ImageFolderSource,
    VideoFileSource,
    open_source,
)
from arena.vision.sources_http import MjpegSource, ShotSource


def _gray(value: int) -> np.ndarray:
    return np.full((48, 64, 3), value, np.uint8)


async def _all(source) -> list:
    return [frame async for frame in source.frames()]


async def test_image_folder_is_read_in_name_order_with_frame_clock(tmp_path: Path) -> None:
    for name, value in (("b_002.png", 20), ("a_010.jpg", 10), ("c_001.jpg", 30)):
        cv2.imwrite(str(tmp_path / name), _gray(value))
    (tmp_path / "notes.txt").write_text("not an image")
    source = ImageFolderSource(tmp_path, fps=10.0)
    frames = await _all(source)
    assert [f.seq for f in frames] == [0, 1, 2]
    assert [f.t for f in frames] == pytest.approx([0.0, 0.1, 0.2])
    means = [
        cv2.imdecode(np.frombuffer(f.data, np.uint8), cv2.IMREAD_GRAYSCALE).mean() for f in frames
    ]
    assert means == pytest.approx([10, 20, 30], abs=2)
    assert source.status == SourceStatus.ENDED


async def test_every_folder_image_format_decodes_and_truncated_ones_do_not(tmp_path: Path) -> None:
    """The pipeline's decoder reads every suffix a folder source accepts, not only JPEG."""
    from arena.vision.sources_local import IMAGE_SUFFIXES

    for n, suffix in enumerate(sorted(IMAGE_SUFFIXES)):
        assert cv2.imwrite(str(tmp_path / f"{n:02d}{suffix}"), _gray(10 + 20 * n)), suffix
    frames = await _all(ImageFolderSource(tmp_path))
    assert len(frames) == len(IMAGE_SUFFIXES)
    for n, frame in enumerate(frames):
        gray, _ = decode_gray(frame)
        assert gray is not None and gray.shape == (48, 64), n
        assert float(gray.mean()) == pytest.approx(10 + 20 * n, abs=2)
        data = frame.data
        truncated = Frame(seq=frame.seq, t=frame.t, data=data[: len(data) // 2])
        assert decode_gray(truncated)[0] is None, n
    assert decode_gray(Frame(seq=0, t=0.0, data=b"not an image at all"))[0] is None


def test_empty_folder_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match="no images"):
        ImageFolderSource(tmp_path)


async def test_folder_replayed_in_real_time_is_paced(tmp_path: Path) -> None:
    for i in range(4):
        cv2.imwrite(str(tmp_path / f"{i}.jpg"), _gray(i * 10))
    started = time.monotonic()
    frames = await _all(ImageFolderSource(tmp_path, fps=20.0, realtime=True))
    assert time.monotonic() - started >= 3 / 20.0
    assert frames[-1].t >= started  # stamped on the monotonic clock, not media time


async def test_video_file_frames_carry_the_file_timestamps(tmp_path: Path) -> None:
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (64, 48))
    for i in range(5):
        writer.write(_gray(i * 40))
    writer.release()
    frames = await _all(VideoFileSource(path))
    assert [f.t for f in frames] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    assert [round(f.image.mean() / 40) for f in frames] == [0, 1, 2, 3, 4]


async def test_unreadable_video_file_is_a_source_error(tmp_path: Path) -> None:
    path = tmp_path / "broken.mp4"
    path.write_bytes(b"\x00" * 1000)
    latest = LatestFrame(VideoFileSource(path))
    await latest.start()
    with pytest.raises(SourceError, match="cannot open"):
        await latest.get()
    await latest.stop()


async def test_missing_device_is_offline_and_retried() -> None:
    source = DeviceSource(57, width=1920, height=1080, fps=30, focus=0, backoff=Backoff(0.02, 0.05))
    latest = LatestFrame(source)
    await latest.start()
    await asyncio.sleep(0.3)
    await latest.stop()
    assert source.status == SourceStatus.OFFLINE
    assert "cannot open camera device 57" in source.error
    assert source.reconnects >= 2
    assert latest.received == 0


def test_open_source_picks_the_kind_from_the_spec(tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "0.png"), _gray(0))
    (tmp_path / "v.avi").write_bytes(b"")
    assert isinstance(open_source("http://127.0.0.1:9/video"), MjpegSource)
    assert isinstance(open_source("http://127.0.0.1:9/video", mode="shot"), ShotSource)
    assert isinstance(open_source("http://127.0.0.1:9/photo.jpg"), ShotSource)
    assert isinstance(open_source("2"), DeviceSource)
    assert isinstance(open_source(str(tmp_path)), ImageFolderSource)
    assert isinstance(open_source("v.avi", base_dir=tmp_path), VideoFileSource)
    with pytest.raises(SourceError, match="not an http"):
        open_source(str(tmp_path / "nope"))
    with pytest.raises(SourceError, match="unknown HTTP mode"):
        open_source("http://127.0.0.1:9/video", mode="rtsp")


async def _first(source, count: int) -> list:
    """The first `count` frames of a (possibly endless) source."""
    frames = []
    async for frame in source.frames():
        frames.append(frame)
        if len(frames) == count:
            break
    return frames


async def test_looping_folder_starts_over_with_rising_seq(tmp_path: Path) -> None:
    for index, value in enumerate((10, 20, 30)):
        cv2.imwrite(str(tmp_path / f"{index}.png"), _gray(value))
    source = ImageFolderSource(tmp_path, fps=200.0, realtime=True, loop=True)
    frames = await _first(source, 7)
    values = [int(cv2.imdecode(np.frombuffer(f.data, np.uint8), 0)[0, 0]) for f in frames]
    assert values == [10, 20, 30, 10, 20, 30, 10]
    assert [f.seq for f in frames] == list(range(7))
    assert all(b.t > a.t for a, b in itertools.pairwise(frames))


async def test_looping_video_file_starts_over(tmp_path: Path) -> None:
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 100.0, (64, 48))
    for value in (40, 120, 200):
        writer.write(_gray(value))
    writer.release()
    frames = await _first(VideoFileSource(path, realtime=True, loop=True), 6)
    levels = [round(f.image[0, 0, 0] / 40) * 40 for f in frames]
    assert levels == [40, 120, 200, 40, 120, 200]
    once = await _all(VideoFileSource(path, realtime=True))
    assert len(once) == 3
