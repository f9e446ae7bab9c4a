"""Recordings: rotation, pruning, a full queue, a file cut short, and what a reader gets back."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from arena.bus import GAME, POSES, Bus, GameFrame
from arena.config import RecordingConfig
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena.recording import schemas
from arena.recording.reader import RecordingError, iter_recording, recording_info
from arena.recording.recorder import Recorder, pose_message
from arena.recording.writer import RecordingLimits, RecordingWriter, list_recordings, prune

REPO = Path(__file__).resolve().parent.parent


def _pose(robot: str, x: float, t: float) -> RobotPose:
    return RobotPose(robot, 4, Pose2D(x, 0.5, 0.25), t, PoseSource.CAMERA, seen_t=t - 0.01)


class FakeWall:
    def __init__(self) -> None:
        self.now = time.time()  # file ages come from the files' real modification times

    def __call__(self) -> float:
        return self.now


def _write(writer: RecordingWriter, count: int, start: int = 0) -> None:
    for i in range(start, start + count):
        writer.put(schemas.POSES, 1_000_000_000 + i, pose_message, _pose("r1", i * 0.001, i))


def test_poses_read_back_as_written_with_schemas_foxglove_can_use(tmp_path: Path) -> None:
    writer = RecordingWriter(tmp_path, RecordingLimits())
    writer.start()
    _write(writer, 300)
    writer.stop()
    [recording] = list_recordings(tmp_path)
    with (tmp_path / recording.name).open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        [schema] = summary.schemas.values()
        [channel] = summary.channels.values()
        assert (schema.name, schema.encoding) == ("arena.RobotPose", "jsonschema")
        assert (channel.topic, channel.message_encoding) == ("/poses", "json")
    messages = list(iter_recording(tmp_path / recording.name))
    assert [m.data["pose"]["x"] for m in messages] == [i * 0.001 for i in range(300)]
    assert messages[7].data == {
        "robot": "r1",
        "marker_id": 4,
        "pose": {"x": 0.007, "y": 0.5, "yaw": 0.25},
        "source": "camera",
        "t": 7,
        "seen_t": 6.99,
        "stale": False,
    }
    info = recording_info(tmp_path / recording.name)
    assert info.complete and info.messages == 300 and info.topics == {"/poses": 300}


def test_files_rotate_at_their_size_and_the_oldest_go_past_the_total(tmp_path: Path) -> None:
    wall = FakeWall()
    limits = RecordingLimits(max_file_bytes=40_000, max_total_bytes=30_000)
    writer = RecordingWriter(tmp_path, limits, wall_clock=wall)
    writer.start()
    for n in range(24):
        wall.now += 1.0  # every file its own name
        _write(writer, 100, start=n * 100)
        # wait until the writer has taken them (it is a thread of its own)
        while writer.written < (n + 1) * 100:
            time.sleep(0.005)
    writer.stop()
    files = list_recordings(tmp_path)
    assert writer.files_started > 3
    assert len(files) < writer.files_started  # the oldest were deleted
    assert sum(f.size for f in files) <= limits.max_total_bytes
    assert all(f.size <= limits.max_file_bytes + 4096 for f in files)  # + the summary
    # what is left is the newest messages, in order, with none lost between kept files
    xs = [m.data["t"] for f in files for m in iter_recording(tmp_path / f.name)]
    assert xs == list(range(xs[0], 2400))


def test_a_file_rotates_when_it_is_old_and_old_files_are_pruned(tmp_path: Path) -> None:
    wall = FakeWall()
    limits = RecordingLimits(max_file_s=60.0, max_age_s=3600.0)
    (tmp_path / "arena-20200101T000000Z.mcap").write_bytes(b"old")
    os.utime(tmp_path / "arena-20200101T000000Z.mcap", (wall.now - 7200, wall.now - 7200))
    (tmp_path / "notes.txt").write_text("not a recording: never touched")
    writer = RecordingWriter(tmp_path, limits, wall_clock=wall)
    writer.start()
    assert not (tmp_path / "arena-20200101T000000Z.mcap").exists()
    _write(writer, 10)
    while writer.written < 10:
        time.sleep(0.005)
    wall.now += 61.0
    _write(writer, 10, start=10)
    writer.stop()
    assert writer.files_started == 2
    assert len(list_recordings(tmp_path)) == 2
    assert (tmp_path / "notes.txt").exists()


def test_prune_never_deletes_the_file_being_written(tmp_path: Path) -> None:
    for name in ("arena-20200101T000000Z.mcap", "arena-20200101T000001Z.mcap"):
        (tmp_path / name).write_bytes(b"x" * 100)
    removed = prune(
        tmp_path, RecordingLimits(max_total_bytes=50), "arena-20200101T000001Z.mcap", time.time()
    )
    assert removed == ["arena-20200101T000000Z.mcap"]
    assert [f.name for f in list_recordings(tmp_path)] == ["arena-20200101T000001Z.mcap"]


def test_a_full_queue_drops_and_counts_instead_of_blocking(tmp_path: Path) -> None:
    writer = RecordingWriter(tmp_path, RecordingLimits(queue_size=10))
    # not started: nothing drains the queue
    _write(writer, 25)
    assert writer.dropped == 15


def test_a_value_that_cannot_be_json_is_counted_not_fatal(tmp_path: Path) -> None:
    writer = RecordingWriter(tmp_path, RecordingLimits())
    writer.start()
    writer.put(schemas.POSES, 1, lambda v: {"x": float("nan")}, None)
    _write(writer, 3)
    writer.stop()
    assert (writer.failed, writer.written) == (1, 3)


def test_the_recorder_takes_poses_and_game_ticks_with_events_or_a_due_snapshot(
    tmp_path: Path,
) -> None:
    bus = Bus()
    writer = RecordingWriter(tmp_path, RecordingLimits())
    writer.start()
    now = [0]
    unsubscribe = Recorder(bus, writer, 1.0, wall_clock_ns=lambda: now[0]).start()
    bus.publish(POSES, _pose("r2", 1.0, 3.0))
    for tick in range(30):
        now[0] = tick * 100_000_000  # 10 Hz ticks, a snapshot due every second
        events = ({"type": "kill", "player": "r2"},) if tick == 4 else ()
        bus.publish(GAME, GameFrame(tick, {"tick": tick}, {"state": "running"}, events))
    unsubscribe()
    bus.publish(POSES, _pose("r2", 2.0, 4.0))  # after unsubscribing: not recorded
    writer.stop()
    [recording] = list_recordings(tmp_path)
    messages = list(iter_recording(tmp_path / recording.name))
    assert [m.topic for m in messages].count("/poses") == 1
    game = [m.data for m in messages if m.topic == "/game"]
    assert [g["tick"] for g in game] == [0, 4, 10, 20]
    assert [g["snapshot"] is not None for g in game] == [True, False, True, True]
    assert game[1]["events"] == [{"type": "kill", "player": "r2"}]


def test_a_recording_cut_short_by_a_killed_process_reads_up_to_its_last_chunk(
    tmp_path: Path,
) -> None:
    child = textwrap.dedent(
        f"""
        import sys, time
        from pathlib import Path
        from arena.recording import schemas
        from arena.recording.recorder import pose_message
        from arena.recording.writer import RecordingLimits, RecordingWriter
        from tests.test_recording import _pose
        writer = RecordingWriter(Path({str(tmp_path)!r}), RecordingLimits(flush_s=0.05))
        writer.start()
        for i in range(500):
            writer.put(schemas.POSES, 10**9 + i, pose_message, _pose("r1", i, i))
        while writer.written < 500:
            time.sleep(0.01)
        print(writer.current, flush=True)
        time.sleep(600)
        """
    )
    process = subprocess.Popen(
        [sys.executable, "-c", child], cwd=REPO, stdout=subprocess.PIPE, text=True
    )
    try:
        assert process.stdout is not None
        path = tmp_path / process.stdout.readline().strip()
        deadline = time.monotonic() + 60
        while sum(1 for _ in iter_recording(path)) < 500:
            assert time.monotonic() < deadline, "the writer never flushed its chunk"
            time.sleep(0.05)
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    info = recording_info(path)
    assert not info.complete and info.messages == 500
    assert [m.data["t"] for m in iter_recording(path)] == list(range(500))
    # and the part of a chunk that was being written when it died is simply not there
    with path.open("ab") as stream:
        stream.write(b"\x06" + b"\xff" * 40)
    assert sum(1 for _ in iter_recording(path)) == 500


def test_a_file_that_is_not_a_recording_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    path.write_bytes(b"PK\x03\x04 not mcap at all")
    with pytest.raises(RecordingError, match=r"x\.mcap: not an MCAP file"):
        list(iter_recording(path))
    (tmp_path / "empty.mcap").write_bytes(b"\x89MC")  # killed before its header was out
    assert list(iter_recording(tmp_path / "empty.mcap")) == []
    with pytest.raises(RecordingError, match="cannot open"):
        list(iter_recording(tmp_path / "missing.mcap"))


def test_a_relative_recording_dir_is_under_the_data_dir(tmp_path: Path) -> None:
    assert RecordingConfig(dir=Path("rec")).directory(tmp_path) == tmp_path / "rec"
    assert RecordingConfig(dir=tmp_path / "abs").directory(Path("/elsewhere")) == tmp_path / "abs"


@pytest.mark.browser
async def test_the_console_lists_recordings_and_downloads_one(
    pg_database: str, tmp_path: Path, browser_page: Any
) -> None:
    from tests.http_kit import served_config, serving
    from tests.operator_kit import PASSWORD

    folder = tmp_path / "data" / "rec"
    earlier = RecordingWriter(folder, RecordingLimits())  # an earlier run's file
    earlier.start()
    _write(earlier, 50)
    earlier.stop()
    [recorded] = list_recordings(folder)
    page = browser_page
    config = served_config(tmp_path, recording={"dir": "rec"})
    async with serving(config, pg_database) as server:
        await page.goto(f"{server.url}/operator")
        await page.fill("#password", PASSWORD)
        await page.click("#login button[type=submit]")
        link = page.locator("#recordings a")
        await link.first.wait_for()
        assert await link.count() == 1
        assert await link.text_content() == recorded.name
        assert "messages written" in await page.locator("#recordings-state").text_content()
        href = await link.get_attribute("href")
        size = await page.evaluate(
            "async (href) => (await (await fetch(href)).arrayBuffer()).byteLength", href
        )
        assert size == recorded.size
        await page.screenshot(path=str(tmp_path / "console.png"), full_page=True)
