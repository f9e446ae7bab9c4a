"""The player page (/play) in Chromium against a `/game` namespace that speaks the game server's
messages: welcome with the robot camera and world, snapshots, events, video frames; the page
sends ready, drive at 20 Hz and fire."""

from __future__ import annotations

import asyncio
import math
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pytest
import pytest_asyncio
import socketio
from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.model.types import Pose2D
from arena.sim.fpv.floor import FloorTexture
from arena.sim.fpv.renderer import FpvRenderer
from arena.sim.fpv.world import DEFAULT_INTRINSICS, DEFAULT_MOUNT, DEMO_BOUNDS, DEMO_WORLD

pytestmark = pytest.mark.browser

POSE = Pose2D(-0.6, 0.0, 0.1)
WORLD = {
    "bounds": {"x_min": DEMO_BOUNDS.x_min, "y_min": DEMO_BOUNDS.y_min,
               "x_max": DEMO_BOUNDS.x_max, "y_max": DEMO_BOUNDS.y_max},
    "obstacles": [{"type": "cylinder", "position": [0.3, -0.3], "size": 0.14, "height": 0.12}],
    "zombie_kinds": [{"name": "walker"}, {"name": "runner"}, {"name": "brute"}],
    "zombie_states": ["spawn", "walk", "attack", "dying"],
}  # fmt: skip

if TYPE_CHECKING:
    from playwright.async_api import Page


def snapshot(t: float) -> dict:
    """Three zombies walking at the robot, in arena/game/snapshot.py's shape."""
    xs = [round(0.4 - 0.05 * t + 0.2 * i, 3) for i in range(3)]
    return {
        "round": 2,
        "score": 150,
        "players": [{"id": "p-1", "lives": 2, "rapid_fire": False, "pose": [-0.6, 0.0, 0.1]}],
        "zombies": {"id": [1, 2, 3], "kind": [0, 1, 2], "state": [1, 1, 2], "x": xs,
                    "y": [-0.2, 0.0, 0.2], "heading": [math.pi] * 3, "phase": [0.0] * 3,
                    "hp": [1, 1, 3]},
        "bullets": {"id": [], "x": [], "y": [], "heading": []},
        "pickups": [],
    }  # fmt: skip


class FakeGame:
    """`/game` as the game server speaks it, recording what the page sends."""

    def __init__(self) -> None:
        self.sio = socketio.AsyncServer(async_mode="aiohttp")
        self.received: list[tuple[str, object]] = []
        self.frames_acked = 0
        self.sid: str | None = None
        self.video = True  # send the robot's video
        renderer = FpvRenderer(FloorTexture(DEMO_WORLD), DEFAULT_INTRINSICS, DEFAULT_MOUNT)
        self.jpeg = renderer.jpeg(POSE)
        for name in ("drive", "fire", "ready"):
            self.sio.on(name, self._recorder(name), namespace="/game")
        self.sio.on("connect", self.connect, namespace="/game")

    def _recorder(self, name: str):
        async def record(sid: str, data: object = None) -> dict:
            self.received.append((name, data))
            return {"ok": True}

        return record

    async def connect(self, sid: str, environ: dict) -> None:
        self.sid = sid
        camera = {
            "intrinsics": DEFAULT_INTRINSICS.message(),
            "mount": {"forward": DEFAULT_MOUNT.forward, "right": DEFAULT_MOUNT.right,
                      "height": DEFAULT_MOUNT.height, "pitch": DEFAULT_MOUNT.pitch},
        }  # fmt: skip
        welcome = {"player": "p-1", "robot": "r1", "world": WORLD, "camera": camera,
                   "snapshot": snapshot(0.0)}  # fmt: skip
        await self.sio.emit("welcome", welcome, to=sid, namespace="/game")

    def _acked(self) -> None:
        self.frames_acked += 1

    async def run(self) -> None:
        """Video at 15 fps and snapshots at 30 Hz to the connected page."""
        t = 0.0
        while True:
            await asyncio.sleep(1 / 30)
            t += 1 / 30
            if self.sid is None:
                continue
            await self.sio.emit("snapshot", snapshot(t), to=self.sid, namespace="/game")
            if self.video and round(t * 30) % 2 == 0:
                header = {"pose": [POSE.x, POSE.y, POSE.yaw]}
                await self.sio.emit("frame", (header, self.jpeg), to=self.sid,
                                    namespace="/game", callback=self._acked)  # fmt: skip


@dataclass(frozen=True)
class PlayPage:
    """/play open in Chromium (`page`) against the fake `/game` namespace (`game`)."""

    page: Page
    game: FakeGame


@pytest_asyncio.fixture
async def play_page(browser_page) -> AsyncIterator[PlayPage]:
    """/play served by the real static routes with the fake /game beside them."""
    from arena.http.static import setup_static

    game = FakeGame()
    app = web.Application()
    setup_static(app)
    game.sio.attach(app)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    runner = asyncio.create_task(game.run())
    page = browser_page
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    await page.set_viewport_size({"width": 960, "height": 540})
    try:
        await page.goto(str(server.make_url("/play")))
        yield PlayPage(page, game)
        assert errors == []
    finally:
        await page.close()  # the page's websocket first: the server waits for open ones
        runner.cancel()
        await asyncio.gather(runner, return_exceptions=True)
        await server.close()


async def test_play_page_shows_the_game_and_sends_the_players_input(
    play_page, tmp_path: Path
) -> None:
    await play_page.page.wait_for_function(
        "window.arenaPlayer?.player.view.stats.arrivalMs.n >= 3", timeout=20_000
    )
    assert ("ready", None) in play_page.game.received
    assert play_page.game.frames_acked >= 3
    assert await play_page.page.text_content(".hud-score") == "Score 150"
    assert await play_page.page.text_content(".hud-round") == "Round 2"
    assert await play_page.page.get_attribute(".hud-lives", "aria-label") == "2 lives"
    assert await play_page.page.evaluate("arenaPlayer.player.view.zombies.drawn") == 3
    await play_page.page.keyboard.down("KeyW")
    await asyncio.sleep(0.5)
    await play_page.page.keyboard.up("KeyW")
    await play_page.page.keyboard.press("Space")
    await asyncio.sleep(0.3)
    drives = [data for name, data in play_page.game.received if name == "drive"]
    assert {"left": 10, "right": 10} in drives
    assert drives[-1] == {"left": 0, "right": 0}
    assert ("fire", None) in play_page.game.received
    # A hit from the left flashes the left side.
    await play_page.game.sio.emit("events", [{"type": "player_hit", "player": "p-1", "direction": 1.5}],
                        to=play_page.game.sid, namespace="/game")  # fmt: skip
    await play_page.page.wait_for_selector(".hud-flash.on[data-side='left']")
    await play_page.page.screenshot(path=str(tmp_path / "play.png"))
    # Frozen: the reason in words.
    await play_page.game.sio.emit("events", [{"type": "player_frozen", "player": "p-1",
                                    "reason": "pose_stale"}], to=play_page.game.sid, namespace="/game")  # fmt: skip
    await play_page.page.wait_for_function(
        "document.querySelector('.hud-status').textContent"
        " === 'Frozen: the camera cannot see your robot'"
    )


async def test_the_minimap_takes_the_pushed_pose_while_no_video_is_drawn(play_page) -> None:
    await play_page.page.wait_for_function("window.arenaPlayer?.player.view.stats.arrivalMs.n >= 1")
    play_page.game.video = False
    tracked = {"robot": "r1", "pose": [0.5, -0.25, 1.0], "pose_t": 1.0, "seen_t": 1.0}
    for _ in range(100):  # a second without video, then the pushed pose places the robot
        await play_page.game.sio.emit("pose", tracked, to=play_page.game.sid, namespace="/game")
        if await play_page.page.evaluate("arenaPlayer.player.robot().x") == 0.5:
            break
        await asyncio.sleep(0.1)
    assert await play_page.page.evaluate("arenaPlayer.player.robot()") == {
        "x": 0.5,
        "y": -0.25,
        "yaw": 1.0,
    }
    await play_page.game.sio.emit(
        "pose", {"pose": "nowhere"}, to=play_page.game.sid, namespace="/game"
    )  # ignored
    play_page.game.video = True  # the video is back: the robot is where its drawn frame says
    await play_page.page.wait_for_function(
        f"arenaPlayer.player.robot().x === {POSE.x}", timeout=20_000
    )
