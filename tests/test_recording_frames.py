"""Camera frames in recordings: Foxglove's CompressedImage as JSON, the JPEG bytes as received, at
most `camera_fps` a camera, bounded while they wait, and the latched state in every file."""

from __future__ import annotations

import base64
import json
import time
from pathlib import Path

from mcap.reader import make_reader

from arena.bus import CAMERA_FRAMES, GAME_WORLD, KIOSK_SCORES, ROBOT_FRAMES, Bus
from arena.model.types import JpegFrame, Pose2D
from arena.recording import schemas
from arena.recording.reader import iter_recording
from arena.recording.recorder import Recorder, pose_message
from arena.recording.writer import RecordingLimits, RecordingWriter, list_recordings
from tests.polling import eventually
from tests.relay_kit import cameras, jpegs, relay_hub, robot, video_url
from tests.test_recording import _pose


class Clock:
    def __init__(self, now: float) -> None:
        self.now = now

    def __call__(self) -> float:
        return self.now


def test_frames_are_compressed_images_of_the_bytes_received_at_most_camera_fps(
    tmp_path: Path,
) -> None:
    bus = Bus()
    writer = RecordingWriter(tmp_path, RecordingLimits())
    writer.start()
    mono = Clock(50.0)
    wall_ns = 1_700_000_000_000_000_000
    recorder = Recorder(
        bus, writer, 1.0, wall_clock_ns=lambda: wall_ns + int((mono.now - 50.0) * 1e9),
        camera_fps=5.0, clock=mono,
    )  # fmt: skip
    unsubscribe = recorder.start()
    images = jpegs(4)
    info = {"robot": "r1", "width": 320, "height": 240, "intrinsics": {"fx": 300.0}}
    for i in range(60):  # 2 s of 30 fps from the overhead camera and from r1's own
        mono.now = 50.0 + i / 30
        data = images[i % 4]
        bus.publish(CAMERA_FRAMES, JpegFrame("top", mono.now - 0.04, data))
        pose = Pose2D(0.1 * i, 0.2, 0.3)
        bus.publish(
            ROBOT_FRAMES, JpegFrame("r1", mono.now - 0.1, data, pose, info if i == 0 else None)
        )
    unsubscribe()
    writer.stop()
    [recording] = list_recordings(tmp_path)
    path = tmp_path / recording.name

    with path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        channels = {c.topic: c for c in summary.channels.values()}
        for topic in ("/cameras/top", "/robots/r1/camera"):
            channel = channels[topic]
            schema = summary.schemas[channel.schema_id]
            assert (schema.name, schema.encoding, channel.message_encoding) == (
                "foxglove.CompressedImage", "jsonschema", "json"
            )  # fmt: skip
            declared = json.loads(schema.data)
            assert declared["properties"]["data"]["contentEncoding"] == "base64"
            assert set(declared["required"]) == {"timestamp", "frame_id", "data", "format"}

    messages = list(iter_recording(path))
    top = [m for m in messages if m.topic == "/cameras/top"]
    own = [m for m in messages if m.topic == "/robots/r1/camera"]
    # 5 a second over 2 s (the bucket starts full: one more at most), the rest skipped by design
    assert len(top) == len(own) and len(top) in (10, 11)
    assert recorder.frames_skipped == 120 - 2 * len(top)
    for m in top + own:
        assert base64.b64decode(m.data["data"]) in images  # the bytes as received
        assert m.data["format"] == "jpeg"
        stamp = m.data["timestamp"]
        captured_ns = stamp["sec"] * 1_000_000_000 + stamp["nsec"]
        lag = 0.04 if m.topic == "/cameras/top" else 0.1
        assert abs((m.log_time_ns - captured_ns) / 1e9 - lag) < 1e-6  # the capture time
    assert own[0].data["frame_id"] == "r1" and own[0].data["pose"] == {
        "x": 0.0,
        "y": 0.2,
        "yaw": 0.3,
    }
    assert "pose" not in top[0].data
    [camera_info] = [m.data for m in messages if m.topic == "/robots/r1/camera_info"]
    assert camera_info == info


def test_frames_waiting_for_the_disk_are_bounded_by_their_bytes(tmp_path: Path) -> None:
    frame = JpegFrame("top", 1.0, jpegs(1)[0])
    writer = RecordingWriter(tmp_path, RecordingLimits(queue_bytes=10 * len(frame.data)))
    channel = schemas.camera_channel("top")
    for i in range(25):  # not started: nothing drains the queue
        writer.put(channel, i, lambda v: {"n": 1}, frame, size=len(frame.data))
    assert (writer.dropped, writer.dropped_frames) == (15, 15)
    writer.put(schemas.POSES, 99, pose_message, _pose("r1", 1.0, 1.0))  # no size: not bounded
    assert writer.dropped == 15
    writer.start()
    writer.stop()
    assert writer.written == 11
    writer.put(channel, 100, lambda v: {"n": 1}, frame, size=len(frame.data))  # room again
    assert writer.dropped_frames == 15


def test_every_file_begins_with_the_latched_world_boards_and_camera_info(tmp_path: Path) -> None:
    bus = Bus()
    bus.publish(GAME_WORLD, {"bounds": [0, 0, 2, 1], "obstacles": []})  # before recording
    writer = RecordingWriter(tmp_path, RecordingLimits(max_file_bytes=4000))
    writer.start()
    now = [1_000]
    recorder = Recorder(bus, writer, 1.0, wall_clock_ns=lambda: now[0], camera_fps=30.0)
    unsubscribe = recorder.start()
    bus.publish(KIOSK_SCORES, {"boards": {"1": {"all": [{"id": 1, "score": 9}]}}})
    bus.publish(ROBOT_FRAMES, JpegFrame("r1", time.monotonic(), b"\xff\xd8x\xff\xd9", None,
                                        {"robot": "r1", "width": 2}))  # fmt: skip
    for i in range(300):
        now[0] += 10_000_000
        writer.put(schemas.POSES, now[0], pose_message, _pose("r1", i * 0.01, i))
    unsubscribe()
    writer.stop()
    files = list_recordings(tmp_path)
    assert len(files) >= 3
    for f in files:
        messages = list(iter_recording(tmp_path / f.name))
        latched = {m.topic: m.data for m in messages[:3]}
        assert latched["/game/world"] == {"bounds": [0, 0, 2, 1], "obstacles": []}
        assert latched["/kiosk"]["boards"]["1"]["all"][0]["score"] == 9
        assert latched["/robots/r1/camera_info"] == {"robot": "r1", "width": 2}
        # written at the time of the file's first message: no file starts before it began
        assert len({m.log_time_ns for m in messages[:4]}) == 1


async def test_the_relay_hands_the_recording_every_good_frame_with_its_stamp() -> None:
    recorded: list[JpegFrame] = []
    async with (
        cameras(1) as (cam,),
        relay_hub([robot("r1", video_url(cam))], on_frame=recorded.append) as hub,
    ):
        assert recorded == []  # nobody watches: nothing is pulled, nothing recorded
        viewer = await hub.viewer("r1")
        await eventually(lambda: len(viewer.frames) >= 5, 5)
    sent = {header["seq"]: (header, data) for header, data, _ in viewer.frames}
    assert [f.camera_info is not None for f in recorded].count(True) == 1
    assert recorded[0].camera_info is not None and recorded[0].camera_info["width"] == 320
    by_time = {f.t: f for f in recorded}
    for header, data in sent.values():
        frame = by_time[header["t"]]
        assert frame.data == data and frame.source == "r1"


def test_a_replayed_frame_or_game_tick_that_is_malformed_is_skipped() -> None:
    from arena.recording.replayer import frame_from_message, game_from_message

    jpeg = jpegs(1)[0]
    good = {"format": "jpeg", "data": base64.b64encode(jpeg).decode(), "t": 1.5,
            "pose": {"x": 1, "y": 2, "yaw": 0.5}}  # fmt: skip
    frame = frame_from_message("r1", good)
    assert frame is not None and frame.data == jpeg and frame.pose == Pose2D(1, 2, 0.5)
    for bad in (None, [], {**good, "format": "png"}, {**good, "data": "not base64!"},
                {**good, "data": base64.b64encode(b"GIF89a").decode()}, {**good, "t": "x"},
                {**good, "data": "A" * (6 * 2**20)}):  # fmt: skip
        assert frame_from_message("r1", bad) is None
    assert frame_from_message("r1", {**good, "pose": {"x": "1"}}).pose is None  # type: ignore[union-attr]
    tick = {"tick": 3, "events": [{"type": "kill"}], "summary": {}, "snapshot": None}
    assert game_from_message(tick) is not None
    for bad_tick in ({**tick, "tick": True}, {**tick, "events": [1]}, {**tick, "summary": []},
                     {**tick, "snapshot": "x"}, {**tick, "events": [{"type": 5}]}):  # fmt: skip
        assert game_from_message(bad_tick) is None


async def test_a_replay_seek_brings_the_kiosk_the_boards_recorded_before_that_point(
    tmp_path: Path,
) -> None:
    import socketio
    from aiohttp import ClientSession
    from aiohttp.test_utils import TestServer

    from arena.app.replay import build_replay_app
    from arena.recording.reader import recording_info

    writer = RecordingWriter(tmp_path, RecordingLimits())
    writer.start()
    start = 1_000_000_000_000
    for i in range(100):  # 10 s of poses; the boards change at 5 s
        t = start + i * 100_000_000
        if i in (0, 50):
            boards = {"boards": {}, "statistics": {"games_played": 1 if i == 0 else 2}}
            writer.put(schemas.KIOSK, t, dict, boards, latch="scores")
        writer.put(schemas.POSES, t, pose_message, _pose("r1", i * 0.01, i * 0.1))
    writer.stop()
    [recording] = list_recordings(tmp_path)
    path = tmp_path / recording.name
    server = TestServer(build_replay_app(path, recording_info(path), paused=True), host="127.0.0.1")
    await server.start_server()
    scores: list[int] = []
    client = socketio.AsyncClient()
    client.on(
        "scores", lambda m: scores.append(m["statistics"]["games_played"]), namespace="/kiosk"
    )
    try:
        await client.connect(
            str(server.make_url("/")), namespaces=["/kiosk"], transports=["websocket"]
        )
        await eventually(lambda: scores == [1], timeout_s=10)  # the state at the start
        async with ClientSession() as http:
            for seek, expected in ((7.0, 2), (1.0, 1), (5.5, 2)):
                async with http.post(server.make_url("/api/replay"), json={"seek_s": seek}) as r:
                    assert r.status == 200
                await eventually(lambda e=expected: scores[-1] == e, timeout_s=10)  # type: ignore[misc]
    finally:
        await client.disconnect()
        await server.close()
