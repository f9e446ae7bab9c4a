"""Spectators over a real Redis: the arena's public pushes reach `arena spectate`'s browsers, and a
Redis that goes away costs them a gap, never the arena its pushes."""

from __future__ import annotations

import asyncio
import contextlib
import subprocess
import sys
import uuid
from collections.abc import AsyncIterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pytest
import socketio
from aiohttp.test_utils import TestServer

from arena.app.keys import BUS, KIOSK_BOARDS, SIO, STORE
from arena.app.spectate import build_spectate_app
from arena.bus import POSES
from arena.hub.engineio_compat import _EngineServer
from arena.hub.spectators import SPECTATOR_ROOM, ArenaRedisManager, SpectatorCache, is_public
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena.store import GameResult
from tests.http_kit import served_config, serving
from tests.polling import eventually
from tests.redis_kit import RedisServer

REPO = Path(__file__).resolve().parent.parent


def test_only_public_broadcasts_are_published() -> None:
    emit = {"method": "emit", "event": "diff", "data": [{}], "namespace": "/state", "room": None}
    assert is_public(emit)
    assert is_public({**emit, "room": SPECTATOR_ROOM})
    assert not is_public({**emit, "room": "a-client-sid"})  # one client's message
    assert not is_public({**emit, "namespace": "/game"})
    assert not is_public({**emit, "namespace": "/operator"})
    assert not is_public({**emit, "binary": True})
    assert not is_public({"method": "disconnect", "namespace": "/state", "sid": "x"})


def test_the_cache_keeps_the_newest_per_key_and_a_snapshot_replaces_all() -> None:
    cache = SpectatorCache()

    def message(event: str, body: Any, namespace: str = "/state") -> dict[str, Any]:
        return {"method": "emit", "event": event, "data": [body], "namespace": namespace}

    cache.apply(message("diff", {"poses": [{"robot": "r1", "x": 1}, {"robot": "r2", "x": 2}]}))
    cache.apply(message("diff", {"poses": [{"robot": "r1", "x": 3}], "link_state": "oops"}))
    assert cache.snapshot()["poses"] == [{"robot": "r1", "x": 3}, {"robot": "r2", "x": 2}]
    cache.apply(message("snapshot", {"poses": [{"robot": "r9", "x": 0}], "camera_stats": []}))
    assert cache.snapshot()["poses"] == [{"robot": "r9", "x": 0}]
    for bad in (None, [], "x", {"method": "emit", "data": "x", "namespace": "/state"},
                message("diff", {"poses": [{"robot": 5}, "x"]}), message("diff", [1, 2])):  # fmt: skip
        cache.apply(bad)  # type: ignore[arg-type]
    assert cache.snapshot()["poses"] == [{"robot": "r9", "x": 0}]
    cache.apply(message("scores", {"boards": {}}, "/kiosk"))
    assert cache.scores == {"boards": {}}


def _pose(robot: str, x: float) -> RobotPose:
    return RobotPose(robot, 20, Pose2D(x, 0.25, 0.5), x, PoseSource.CAMERA)


@contextlib.asynccontextmanager
async def _client(url: str, namespace: str) -> AsyncIterator[list[tuple[str, Any]]]:
    received: list[tuple[str, Any]] = []
    client = socketio.AsyncClient(reconnection_delay=0.2, reconnection_delay_max=1)
    for event in ("snapshot", "diff", "scores"):
        client.on(event, lambda body, e=event: received.append((e, body)), namespace=namespace)
    await client.connect(url, namespaces=[namespace], transports=["websocket"])
    try:
        yield received
    finally:
        await client.disconnect()


def _xs(received: list[tuple[str, Any]], robot: str) -> list[float]:
    return [
        p["pose"]["x"]
        for event, body in received
        if event in ("snapshot", "diff")
        for p in body.get("poses", [])
        if p["robot"] == robot
    ]


async def test_spectators_get_the_arenas_poses_and_boards_through_redis_and_survive_its_loss(
    pg_database: str, tmp_path: Path, redis_server: RedisServer
) -> None:
    config = served_config(tmp_path, hub={"redis_url": redis_server.url})
    async with serving(config, pg_database) as arena:
        manager = arena.app[SIO].manager
        assert isinstance(manager, ArenaRedisManager)
        spectate = TestServer(build_spectate_app(config), host="127.0.0.1")
        await spectate.start_server()
        bus = arena.app[BUS]
        try:
            async with (
                _client(str(spectate.make_url("/")), "/state") as watching,
                _client(f"http://127.0.0.1:{arena.port}", "/state") as local,
            ):
                # the spectator's manager subscribes once a client is connected: publish until seen
                xs = iter(range(1, 10**6))

                async def seen() -> bool:
                    bus.publish(POSES, _pose("r1", float(next(xs))))
                    await asyncio.sleep(0.05)
                    return bool(_xs(watching, "r1"))

                await eventually(seen, timeout_s=20)
                last = _xs(watching, "r1")[-1]
                eio = spectate.app[SIO].eio
                assert isinstance(eio, _EngineServer)
                await eventually(seen)
                assert eio.frames_written > 0  # the diffs went out as one frame for all
                # a spectator who comes later gets the state at once (the cache)
                async with _client(str(spectate.make_url("/")), "/state") as later:
                    await eventually(lambda: _xs(later, "r1"), timeout_s=10)
                    assert _xs(later, "r1")[0] >= last
                # the kiosk's boards come from the arena's refresh
                async with _client(str(spectate.make_url("/")), "/kiosk") as kiosk:
                    await eventually(
                        lambda: any(e == "scores" and "boards" in b for e, b in kiosk),
                        timeout_s=20,
                    )

                # Redis goes away: the arena's own clients go on getting every update
                redis_server.stop()
                for i in range(50):
                    bus.publish(POSES, _pose("r1", 100.0 + i))
                    await asyncio.sleep(0.01)
                await eventually(lambda: 149.0 in _xs(local, "r1"), timeout_s=10)
                await eventually(lambda: manager.dropped > 0, timeout_s=10)
                assert 149.0 not in _xs(watching, "r1")

                # ... and when it is back, the spectators follow again
                redis_server.start()

                async def seen_again() -> bool:
                    bus.publish(POSES, _pose("r1", 500.0))
                    await asyncio.sleep(0.1)
                    return 500.0 in _xs(watching, "r1")

                await eventually(seen_again, timeout_s=60, interval_s=0.2)
                assert manager.up
        finally:
            await spectate.close()


@pytest.mark.parametrize("hub", [None, {"redis_url": "http://x"}])
def test_arena_spectate_without_a_redis_url_is_one_clear_line(
    tmp_path: Path, hub: dict[str, str] | None
) -> None:
    text = "[server]\nport = 18555\n" + (
        "" if hub is None else f"[hub]\nredis_url = '{hub['redis_url']}'\n"
    )
    (tmp_path / "arena.toml").write_text(text)
    result = subprocess.run(
        [sys.executable, "-m", "arena", "spectate", "--config", str(tmp_path / "arena.toml")],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and "hub.redis_url" in result.stderr


@pytest.mark.browser
async def test_chromium_on_arena_spectate_shows_the_boards_and_follows_the_poses(
    browser_page, pg_database: str, tmp_path: Path, redis_server: RedisServer
) -> None:
    config = served_config(tmp_path, hub={"redis_url": redis_server.url})
    async with serving(config, pg_database) as arena:
        spectate = TestServer(build_spectate_app(config), host="127.0.0.1")
        await spectate.start_server()
        try:
            now = datetime.now(UTC)
            result = GameResult(id=uuid.uuid4(), started_at=now, ended_at=now, players=1,
                                rounds_reached=3, score=420, robots=("r1",))  # fmt: skip
            await arena.app[STORE].record_game(result, nickname="Ada")
            boards = await arena.app[KIOSK_BOARDS]()
            page = browser_page
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            await page.set_viewport_size({"width": 1920, "height": 1080})
            await page.goto(str(spectate.make_url("/highscores")))
            await page.wait_for_selector("#link[data-state='connected']", state="attached")

            # The arena's push of the boards (as after a game) reaches the kiosk through Redis.
            async def shown() -> bool:
                await arena.app[SIO].emit("scores", boards, namespace="/kiosk")
                return await page.locator("#boards .name", has_text="Ada").count() > 0

            await eventually(shown, interval_s=0.5)
            await page.screenshot(path=str(tmp_path / "spectate-kiosk.png"))
            # /state in the browser: socket.io-client decodes the frames written once for all.
            await page.evaluate("""async () => {
                const { io } = await import('socket.io-client');
                window.seen = [];
                const socket = io('/state', { transports: ['websocket'] });
                const take = (body) => { for (const p of body.poses ?? []) window.seen.push(p.pose.x); };
                socket.on('snapshot', take);
                socket.on('diff', take);
            }""")
            xs = iter(range(1, 10**6))
            sent: list[float] = []

            async def followed() -> bool:
                x = float(next(xs))
                sent.append(x)
                arena.app[BUS].publish(POSES, _pose("r1", x))
                await asyncio.sleep(0.05)
                return len(set(sent) & set(await page.evaluate("window.seen")))

            await eventually(followed, timeout_s=30, until=lambda n: n >= 20)
            eio = spectate.app[SIO].eio
            assert isinstance(eio, _EngineServer) and eio.frames_written > 0
            assert errors == []
        finally:
            await spectate.close()
