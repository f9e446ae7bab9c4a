"""`arena replay`: a recording played onto `/state` as the live server sends it, and its controls."""

from __future__ import annotations

import asyncio
import contextlib
import math
import subprocess
import sys
from collections.abc import AsyncIterator
from pathlib import Path

import pytest
import socketio
from aiohttp import ClientSession
from aiohttp.test_utils import TestServer

from arena.app.replay import build_replay_app
from arena.http.replay import REPLAYER
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena.recording import schemas
from arena.recording.playback import PlaybackClock
from arena.recording.reader import recording_info
from arena.recording.recorder import pose_message
from arena.recording.replayer import pose_from_message
from arena.recording.writer import RecordingLimits, RecordingWriter, list_recordings
from tests.polling import eventually

REPO = Path(__file__).resolve().parent.parent
STEP_NS = 20_000_000  # a pose every 20 ms


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_the_playback_clock_runs_at_its_speed_pauses_and_seeks() -> None:
    fake = FakeClock()
    clock = PlaybackClock(60.0, 1.0, fake)
    fake.now += 2.0
    assert clock.position() == 2.0
    clock.set(speed=2.0)
    fake.now += 1.0
    assert clock.position() == 4.0
    assert clock.wall_delay(10.0) == 3.0  # 6 s of recording at 2x
    clock.set(paused=True)
    fake.now += 5.0
    assert clock.position() == 4.0 and clock.wall_delay(10.0) is None
    assert clock.wall_delay(3.9) == 0.0  # what the paused position has reached is due
    clock.set(seek_s=30.0, paused=False)
    fake.now += 0.5
    assert clock.position() == 31.0
    clock.set(seek_s=-5.0)
    assert clock.position() == 0.0
    fake.now += 1000
    assert clock.position() == 60.0  # held at the end
    with pytest.raises(ValueError, match="speed"):
        clock.set(speed=3.0)


@pytest.mark.parametrize(
    "bad",
    [
        None,
        [],
        {"robot": "r", "pose": {"x": 1, "y": 2}, "source": "camera", "t": 1},
        {"robot": "r", "pose": {"x": 1, "y": 2, "yaw": "0"}, "source": "camera", "t": 1},
        {"robot": "r", "pose": {"x": 10**400, "y": 2, "yaw": 0}, "source": "camera", "t": 1},
        {"robot": "", "pose": {"x": 1, "y": 2, "yaw": 0}, "source": "camera", "t": 1},
        {"robot": "r" * 65, "pose": {"x": 1, "y": 2, "yaw": 0}, "source": "camera", "t": 1},
        {"robot": "r", "pose": {"x": 1, "y": 2, "yaw": 0}, "source": "guess", "t": 1},
        {"robot": "r", "pose": {"x": 1, "y": 2, "yaw": 0}, "source": "camera", "t": True},
        {
            "robot": "r",
            "pose": {"x": 1, "y": 2, "yaw": 0},
            "source": "camera",
            "t": 1,
            "seen_t": "x",
        },
    ],
)
def test_a_malformed_pose_message_is_skipped(bad: object) -> None:
    assert pose_from_message(bad) is None


def _poses(count: int) -> list[RobotPose]:
    return [
        RobotPose(
            f"r{i % 3}",
            10 + i % 3,
            Pose2D(i * 0.001, -i * 0.002, math.remainder(i * 0.01, 6.3)),
            5.0 + i * 0.02,
            PoseSource.FUSED if i % 2 else PoseSource.CAMERA,
            seen_t=5.0 + i * 0.02,
        )
        for i in range(count)
    ]


def _record(directory: Path, poses: list[RobotPose]) -> Path:
    writer = RecordingWriter(directory, RecordingLimits())
    writer.start()
    for i, pose in enumerate(poses):
        writer.put(schemas.POSES, 1_000_000_000_000 + i * STEP_NS, pose_message, pose)
    writer.stop()
    [recording] = list_recordings(directory)
    return directory / recording.name


def _wire(pose: RobotPose) -> dict:
    """A pose as /state sends it (to_jsonable's rounding)."""
    return {
        "robot": pose.robot,
        "marker_id": pose.marker_id,
        "pose": {k: round(getattr(pose.pose, k), 6) for k in ("x", "y", "yaw")},
        "t": round(pose.t, 6),
        "source": pose.source.value,
        "stale": False,
        "seen_t": round(pose.seen_t or 0, 6),
    }


@contextlib.asynccontextmanager
async def _replay(path: Path, **options: object) -> AsyncIterator[tuple[TestServer, list]]:
    app = build_replay_app(path, recording_info(path), **options)  # type: ignore[arg-type]
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    received: list[dict] = []
    client = socketio.AsyncClient()
    client.on("snapshot", lambda snap: received.extend(snap.get("poses", [])), namespace="/state")
    client.on("diff", lambda diff: received.extend(diff.get("poses", [])), namespace="/state")
    try:
        await client.connect(
            str(server.make_url("/")), namespaces=["/state"], transports=["websocket"]
        )
        yield server, received
    finally:
        await client.disconnect()
        await server.close()


async def test_the_replayed_state_stream_is_the_recorded_poses_in_order(tmp_path: Path) -> None:
    poses = _poses(150)
    path = _record(tmp_path, poses)
    async with _replay(path, speed=4.0) as (server, received):
        replayer = server.app[REPLAYER]
        await eventually(lambda: replayer.published == len(poses), timeout_s=30)
        expected = [_wire(p) for p in poses]
        # (one diff holds the newest pose of each robot, so the last pose may come before others)
        await eventually(lambda: expected[-1] in received, timeout_s=30)
    # every pose /state sent is a recorded one, each robot's in the recorded order (a client that
    # is slow to read gets the newest per robot, as from the live server), and each one's last
    assert all(p in expected for p in received)
    for robot in ("r0", "r1", "r2"):
        sent = [expected.index(p) for p in received if p["robot"] == robot]
        assert sent == sorted(sent) and sent[-1] == max(
            i for i, p in enumerate(expected) if p["robot"] == robot
        )


async def test_pause_holds_the_replay_and_a_seek_plays_from_there(tmp_path: Path) -> None:
    poses = _poses(300)  # 6 s
    path = _record(tmp_path, poses)
    async with _replay(path, paused=True) as (server, received):
        url = server.make_url("/api/replay")
        async with ClientSession() as http:
            async with http.get(url) as r:
                state = await r.json()
            assert state["paused"] and state["position_s"] == 0
            assert math.isclose(state["duration_s"], 299 * STEP_NS / 1e9)
            replayer = server.app[REPLAYER]
            # paused at 0: the first pose (at 0 s) is due, nothing after it
            await eventually(lambda: replayer.published == 1)
            origin = {"Origin": str(server.make_url("/")).rstrip("/")}
            async with http.post(url, json={"seek_s": 5.0, "paused": False}, headers=origin) as r:
                assert r.status == 200, await r.text()
                assert not (await r.json())["paused"]
            await eventually(lambda: replayer.published >= 1 + 50, timeout_s=20)
            assert replayer.published == 51, replayer.published
            await eventually(lambda: _wire(poses[-1]) in received, timeout_s=30)
            # after the seek, nothing from before 5 s was sent again
            seek_index = 250
            after = received[received.index(_wire(poses[0])) + 1 :]
            assert all(p in [_wire(q) for q in poses[seek_index:]] for p in after)
            for bad in ({"speed": 3}, {"speed": True}, {"paused": 1}, {"seek_s": "1"},
                        {"seek_s": 10**400}, {"rewind": 1}):  # fmt: skip
                async with http.post(url, json=bad, headers=origin) as r:
                    assert r.status == 400, bad
                    assert (await r.json())["error"]


@pytest.mark.parametrize(
    ("content", "message"),
    [(None, "cannot open"), (b"not an mcap", "not an MCAP file")],
)
def test_arena_replay_of_a_bad_file_is_one_clear_line(
    tmp_path: Path, content: bytes | None, message: str
) -> None:
    path = tmp_path / "x.mcap"
    if content is not None:
        path.write_bytes(content)
    result = subprocess.run(
        [sys.executable, "-m", "arena", "replay", str(path), "--port", "1"],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and message in result.stderr


@pytest.mark.browser
async def test_the_replay_page_shows_the_robots_and_pauses(
    tmp_path: Path, browser_page: object
) -> None:
    page = browser_page
    path = _record(tmp_path, _poses(600))  # 12 s
    async with _replay(path) as (server, _):
        await page.goto(str(server.make_url("/replay")))  # type: ignore[attr-defined]
        rows = page.locator("#robots tbody tr")  # type: ignore[attr-defined]
        await rows.nth(2).wait_for()
        await page.locator("#link", has_text="replaying").wait_for()  # type: ignore[attr-defined]
        assert (await rows.nth(0).locator("td").first.text_content()) == "r0"
        await page.click("#play")  # type: ignore[attr-defined]
        await page.locator("#play", has_text="Play").wait_for()  # type: ignore[attr-defined]
        assert server.app[REPLAYER].clock.state().paused
        await page.screenshot(path=str(tmp_path / "replay.png"))  # type: ignore[attr-defined]
    await asyncio.sleep(0)
