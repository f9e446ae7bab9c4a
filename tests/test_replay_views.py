"""`arena replay` of a game: the recorded robot's player view (its video with the game drawn over
it, paused with the replay) and the kiosk's recorded boards, in Chromium."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import pytest_asyncio
from aiohttp import ClientSession, web
from aiohttp.test_utils import TestServer

from arena.app.replay import build_replay_app
from arena.bus import GAME, GAME_WORLD, KIOSK_SCORES, POSES, ROBOT_FRAMES, Bus, GameFrame
from arena.http.replay import REPLAYER
from arena.model.types import JpegFrame, Pose2D, PoseSource, RobotPose
from arena.recording.reader import recording_info
from arena.recording.recorder import Recorder
from arena.recording.writer import RecordingLimits, RecordingWriter, list_recordings
from arena.sim.fpv.floor import FloorTexture
from arena.sim.fpv.renderer import FpvRenderer
from arena.sim.fpv.world import DEFAULT_INTRINSICS, DEFAULT_MOUNT, DEMO_WORLD
from tests.polling import eventually
from tests.test_play_page import POSE, WORLD, snapshot

pytestmark = [pytest.mark.browser, pytest.mark.timeout(180)]  # Chromium and a 30 s replay

CAMERA = {
    "intrinsics": DEFAULT_INTRINSICS.message(),
    "mount": {"forward": DEFAULT_MOUNT.forward, "right": DEFAULT_MOUNT.right,
              "height": DEFAULT_MOUNT.height, "pitch": DEFAULT_MOUNT.pitch},
}  # fmt: skip
BOARDS = {
    "boards": {"1": {"all": [{"id": 7, "nickname": "Replayed Rita", "score": 4242}], "today": []}},
    "statistics": {"games_played": 1, "average_round": 3.0, "highest_round": 3,
                   "average_score": 4242.0, "highest_score": 4242},
}  # fmt: skip


GAME_OVER = {
    "type": "game_over", "game_id": "g-1", "score": 150, "rounds_reached": 2, "duration_s": 30.0,
    "players": ["p-1"], "robots": ["r1"], "kills": [3], "reason": "finished",
}  # fmt: skip


def _record(folder: Path, seconds: float = 30.0, hz: float = 15.0) -> Path:
    """A game recorded as `arena serve` records it: r1's player view at `hz`, with its video;
    the game ends (GAME_OVER) on its last tick."""
    bus = Bus()
    writer = RecordingWriter(folder, RecordingLimits())
    writer.start()
    now = {"mono": 100.0}
    wall0 = 1_800_000_000_000_000_000
    recorder = Recorder(
        bus, writer, 0.5, wall_clock_ns=lambda: wall0 + int((now["mono"] - 100.0) * 1e9),
        camera_fps=hz, clock=lambda: now["mono"],
    )  # fmt: skip
    unsubscribe = recorder.start()
    bus.publish(GAME_WORLD, WORLD)
    bus.publish(KIOSK_SCORES, BOARDS)
    jpeg = FpvRenderer(FloorTexture(DEMO_WORLD), DEFAULT_INTRINSICS, DEFAULT_MOUNT).jpeg(POSE)
    for i in range(int(seconds * hz)):
        t = now["mono"] = 100.0 + i / hz
        pose = POSE
        bus.publish(POSES, RobotPose("r1", 21, pose, t, PoseSource.FUSED, seen_t=t))
        game = {**snapshot(i / hz), "players": [{**snapshot(0)["players"][0], "robot": "r1"}]}
        last = i == int(seconds * hz) - 1
        bus.publish(GAME, GameFrame(i, game, {"state": "running"}, (GAME_OVER,) if last else ()))
        info = {**CAMERA, "robot": "r1"} if i == 0 else None
        bus.publish(
            ROBOT_FRAMES, JpegFrame("r1", t - 0.02, jpeg, Pose2D(POSE.x, POSE.y, POSE.yaw), info)
        )
    unsubscribe()
    writer.stop()
    [recording] = list_recordings(folder)
    return folder / recording.name


@dataclass(frozen=True)
class Replay:
    """`arena replay`'s app over one recording, served on loopback."""

    server: TestServer
    app: web.Application


@pytest_asyncio.fixture
async def replay(tmp_path: Path) -> AsyncIterator[Replay]:
    path = _record(tmp_path)
    app = build_replay_app(path, recording_info(path))
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    try:
        yield Replay(server, app)
    finally:
        await server.close()


async def _player_view(page: Any, server: TestServer, frames: int) -> list[str]:
    """r1's replayed player view open at 960x540 with `frames` video frames arrived; the page's
    errors (a list that grows)."""
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    await page.set_viewport_size({"width": 960, "height": 540})
    await page.goto(str(server.make_url("/play?robot=r1")))
    await page.wait_for_function(
        f"window.arenaReplay?.player.view.stats.arrivalMs.n >= {frames}", timeout=30_000
    )
    return errors


async def test_the_replayed_player_view_shows_the_recorded_video_and_game_and_pauses(
    replay: Replay, browser_page: Any, tmp_path: Path
) -> None:
    page = browser_page
    # the recorded video reaches the view, and the recorded game is drawn over it
    errors = await _player_view(page, replay.server, frames=5)
    await page.wait_for_function(
        "window.arenaReplay.player.view.zombies.drawn === 3", timeout=30_000
    )
    drawn = await page.evaluate("arenaReplay.player.robot()")  # the video frame's stamped pose
    assert (drawn["x"], drawn["y"], drawn["yaw"]) == pytest.approx((POSE.x, POSE.y, POSE.yaw))
    assert await page.locator(".touch").is_hidden()  # nothing to drive
    await page.screenshot(path=str(tmp_path / "replay-play.png"))

    # pause from the page's own bar: the clock holds, and no frame comes any more
    await page.click("#watch-play")
    await page.wait_for_function("document.body.dataset.paused === 'true'")
    async with ClientSession() as http:
        async with http.get(replay.server.make_url("/api/replay")) as answer:
            held = await answer.json()
        assert held["paused"]
        frames = await page.evaluate("arenaReplay.frames()")
        await asyncio.sleep(1.0)  # a second of replay would bring 15 frames
        assert await page.evaluate("arenaReplay.frames()") <= frames + 1  # one in flight at most
        async with http.get(replay.server.make_url("/api/replay")) as answer:
            assert (await answer.json())["position_s"] == held["position_s"]
        # back to the start (a loaded machine may have reached the recording's end), play again
        # from the page: frames come again
        async with http.post(replay.server.make_url("/api/replay"), json={"seek_s": 0}) as answer:
            assert answer.status == 200 and (await answer.json())["paused"]
        frames = await page.evaluate("arenaReplay.frames()")
        await page.click("#watch-play")
        await page.wait_for_function(f"arenaReplay.frames() > {frames + 3}", timeout=30_000)
    # the page sends nothing that drives: a drive is refused
    refusal = await page.evaluate(
        "new Promise((ok) => arenaReplay.socket.emit('drive', {left: 1, right: 1}, ok))"
    )
    assert refusal["ok"] is False and "replay" in refusal["error"]
    assert errors == []


async def test_the_replayed_player_view_seeks_from_its_bar_and_shows_the_end_of_its_game(
    replay: Replay, browser_page: Any, tmp_path: Path
) -> None:
    page = browser_page
    errors = await _player_view(page, replay.server, frames=1)
    # The bar's slider knows the recording's length; letting it go near the end seeks there.
    await page.wait_for_function("Number(document.querySelector('#watch-seek').max) > 29")
    seek_to = """(s) => {
        const slider = document.querySelector('#watch-seek');
        slider.value = String(s);
        slider.dispatchEvent(new Event('input'));
        slider.dispatchEvent(new Event('change'));
    }"""
    await page.evaluate(seek_to, 27)
    replayer = replay.app[REPLAYER]
    await eventually(lambda: replayer.clock.position() >= 27)
    # The recorded end of the game reaches the view: frozen on it, the score said, no redirect.
    await page.wait_for_function("document.body.dataset.over === '150'", timeout=30_000)
    await page.wait_for_function(
        "document.querySelector('.hud-status').textContent.includes('game over: score 150')"
    )
    await page.screenshot(path=str(tmp_path / "replay-game-over.png"))
    await page.set_viewport_size({"width": 412, "height": 860})  # a phone in a hand
    await page.screenshot(path=str(tmp_path / "replay-game-over-phone.png"))
    await asyncio.sleep(3.5)  # live, the page would have gone to /register by now
    assert page.url.endswith("/play?robot=r1")
    # Back to the start from the slider: the game plays again, no longer frozen.
    await page.evaluate(seek_to, 0)
    await page.wait_for_function("document.body.dataset.over === undefined", timeout=30_000)
    # The HUD says so at its next draw, not in the same step as the page's own state.
    await page.wait_for_function(
        "!document.querySelector('.hud-status').textContent.includes('game over')",
        timeout=30_000,
    )
    frames = await page.evaluate("arenaReplay.frames()")
    await page.wait_for_function(f"arenaReplay.frames() > {frames + 3}", timeout=30_000)
    assert errors == []


async def test_the_replayed_kiosk_shows_the_recorded_boards(
    replay: Replay, browser_page: Any, tmp_path: Path
) -> None:
    page = browser_page
    await page.set_viewport_size({"width": 1280, "height": 720})
    await page.goto(str(replay.server.make_url("/highscores")))
    await page.locator("#board-1 .all li .name").first.wait_for(timeout=20_000)
    assert await page.locator("#board-1 .all li .name").first.text_content() == "Replayed Rita"
    assert await page.locator("#best-score").text_content() == "4242"
    await page.screenshot(path=str(tmp_path / "replay-kiosk.png"))


async def test_a_viewer_must_name_a_recorded_robot(replay: Replay) -> None:
    import socketio

    replayer = replay.app[REPLAYER]
    await eventually(lambda: replayer.published > 0, timeout_s=20)  # the game has begun
    for auth in ({"robot": "nobody"}, {"robot": ["r1"]}, {"robot": "r" * 500}, None):
        client = socketio.AsyncClient()
        with pytest.raises(socketio.exceptions.ConnectionError):
            await client.connect(str(replay.server.make_url("/")), namespaces=["/game"],
                                 transports=["websocket"], auth=auth)  # fmt: skip
        await client.disconnect()
    welcome: list[dict] = []
    client = socketio.AsyncClient()
    client.on("welcome", welcome.append, namespace="/game")
    await client.connect(str(replay.server.make_url("/")), namespaces=["/game"],
                         transports=["websocket"], auth={"robot": "r1"})  # fmt: skip
    try:
        await eventually(lambda: welcome, timeout_s=10)
        assert welcome[0]["robot"] == "r1" and welcome[0]["player"] == "p-1"
        assert welcome[0]["world"]["bounds"] == WORLD["bounds"]
        assert welcome[0]["camera"]["intrinsics"] == CAMERA["intrinsics"]
    finally:
        await client.disconnect()
