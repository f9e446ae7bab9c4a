"""Bad input and faults on the live game server: hostile `/game` messages, the operator's session,
a robot or the camera going away mid-game, the database down at game over, a reload mid-game."""

from __future__ import annotations

import asyncio
import uuid
from pathlib import Path

import asyncpg
import pytest
import socketio

from arena.app.keys import STORE
from arena.hub import game_push
from arena.store import EmbeddedPostgres
from tests.game_server_kit import GameArena, game_arena
from tests.operator_kit import PASSWORD, operator_cookie
from tests.polling import eventually

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]


async def _running(arena: GameArena, browsers: int = 1) -> list:
    """`browsers` players joined and connected; the operator starts the game."""
    players = []
    for _ in range(browsers):
        browser = await arena.browser()
        await browser.start()
        await browser.connect("/game")
        await browser.wait("welcome")
        players.append(browser)
    operator = await arena.browser()
    console = await operator.connect("/operator", cookie=await operator_cookie(arena.base_url))
    await arena.wait_game(lambda g: len(g["players"]) == browsers)
    assert await console.call("start", namespace="/operator") == {"ok": True}
    await arena.wait_game(lambda g: g["state"] == "running")
    return [*players, console]


async def test_hostile_game_messages_are_answered_and_a_flood_is_dropped(
    pg_database: str, tmp_path: Path
) -> None:
    async with game_arena(tmp_path, pg_database, robots=1) as arena:
        a = await arena.browser()
        robot = (await a.start())["robot"]
        game = await a.connect("/game")
        await a.wait("welcome")
        cases = [
            ("drive", "fast", "drive needs {left, right}"),
            ("drive", {"left": "x", "right": 1}, "left must be a number"),
            ("drive", {"left": float("inf"), "right": 1}, "left must be finite"),
            ("drive", {"left": 1e6, "right": 1}, "within"),
            ("drive", {"left": 1, "right": 1, "a": 1, "b": 2, "c": 3}, "too many keys"),
            ("fire", {"held": "yes"}, "send nothing or"),
            ("ready", [1, 2, 3], "send nothing or"),
            ("teleport", {"x": 1}, "unknown event 'teleport'"),
            ("drive", {"left": "x" * 50_000, "right": 1}, "left must be a number"),
        ]
        for event, data, reason in cases:
            ack = await game.call(event, data, namespace="/game", timeout=5)
            assert ack["ok"] is False and reason in ack["error"], (event, ack)
        assert arena.robots[robot].last_command is None
        # Good input still works after all that.
        ack = await game.call("drive", {"left": 1.0, "right": 1.0}, namespace="/game")
        assert ack == {"ok": True}
        await eventually(lambda: arena.robots[robot].last_command is not None)

        # A flood: hundreds of messages without waiting; the server drops this client.
        for _ in range(400):
            await game.emit("fire", None, namespace="/game")
        await eventually(lambda: not game.connected, timeout_s=10.0)
        # The server goes on serving everyone else; the flooder may come back (same seat).
        assert (await arena.game())["state"] == "lobby"
        again = await a.connect("/game")
        assert (await again.call("ready", namespace="/game")) == {"ok": True}


async def test_operator_actions_need_the_operator_session(pg_database: str, tmp_path: Path) -> None:
    async with game_arena(tmp_path, pg_database, robots=2) as arena:
        stranger = await arena.browser()
        with pytest.raises(socketio.exceptions.ConnectionError):
            await stranger.connect("/operator")
        player = await arena.browser()
        await player.start()
        with pytest.raises(socketio.exceptions.ConnectionError):
            await player.connect("/operator", cookie=player.cookie)  # a player is not the operator
        cookie = await operator_cookie(arena.base_url)
        # Login brute force: after five wrong passwords even the right one must wait.
        for _ in range(5):
            status, _ = await stranger.post("/api/operator/login", {"password": "wrong-guess!"})
            assert status == 401
        status, body = await stranger.post("/api/operator/login", {"password": PASSWORD})
        assert status == 429, body

        # A session signed in before the brute force still works.
        console = await (await arena.browser()).connect("/operator", cookie=cookie)
        await eventually(lambda: "snapshot" in arena.browsers[-1].received)
        snap = arena.browsers[-1].received["snapshot"][0]
        assert {"snapshot", "summary", "world", "seats", "links", "poses", "cameras"} <= set(snap)
        links = await arena.browsers[-1].wait("links")
        assert {link["robot"] for link in links} <= {"r1", "r2"} and links[0]["connected"]
        assert [s["robot"] for s in snap["seats"]] == [
            (await player.get("/api/player"))[1]["seat"]["robot"]
        ]
        bad = [
            ("countdown", {"seconds": -1}, "within 0-600"),
            ("countdown", "soon", "countdown needs"),
            ("difficulty", {"level": "nightmare"}, "easy|normal|hard"),
            ("kick", {}, "kick needs"),
            ("refresh_world", {"camera": "nope"}, "no camera named"),
            ("launch", None, "unknown action"),
        ]
        for action, data, reason in bad:
            ack = await console.call(action, data, namespace="/operator")
            assert ack["ok"] is False and reason in ack["error"], (action, ack)
        assert await console.call("countdown", {"seconds": 5}, namespace="/operator") == {
            "ok": True
        }
        assert await console.call("difficulty", {"level": "hard"}, namespace="/operator") == {
            "ok": True
        }
        assert (await console.call("refresh_world", namespace="/operator"))["cameras"] == ["top"]
        # Kick: the robot is released and stopped, the player's /game connection is told and closed.
        game = await player.connect("/game")
        await player.wait("welcome")
        robot = (await player.get("/api/player"))[1]["seat"]["robot"]
        stops = arena.robots[robot].stops
        assert await console.call("kick", {"player": robot}, namespace="/operator") == {"ok": True}
        await player.wait("released", lambda m: m["reason"] == "kicked")
        await eventually(lambda: not game.connected)
        await eventually(lambda: arena.robots[robot].stops > stops)
        assert (await player.get("/api/player"))[1]["seat"] is None
        # The console watches any robot's video through the relay.
        assert await console.call("watch", {"robot": "r2"}, namespace="/operator") == {"ok": True}
        video = await arena.browsers[-1].wait("video", lambda m: m["robot"] == "r2")
        assert video["status"] == "no camera"
        ack = await console.call("watch", {"robot": "r9"}, namespace="/operator")
        assert ack["ok"] is False and "configured robot" in ack["error"]
        assert await console.call("unwatch", {"robot": "r2"}, namespace="/operator") == {"ok": True}
        ack = await console.call("unwatch", {"robot": "r2"}, namespace="/operator")
        assert ack == {"ok": False, "error": "not watching that robot"}
        # Emergency stop and resume from the console.
        assert (await console.call("emergency_stop", namespace="/operator"))["ok"] is True
        assert await console.call("resume", namespace="/operator") == {"ok": True}


async def test_a_robot_that_drops_is_frozen_then_resumes(pg_database: str, tmp_path: Path) -> None:
    async with game_arena(tmp_path, pg_database, robots=1) as arena:
        player, _ = await _running(arena)
        robot = next(iter(arena.robots.values()))
        robot.drop_connection()
        await player.wait(
            "events",
            lambda batch: any(
                e["type"] == "player_frozen" and e["reason"] == "link_down" for e in batch
            ),
        )
        await player.wait(
            "events", lambda batch: any(e["type"] == "player_resumed" for e in batch), 15
        )
        game = await arena.game()
        assert game["state"] == "running" and game["players"][0]["alive"]


async def test_the_camera_going_away_is_told_the_game_goes_on_and_it_comes_back(
    pg_database: str, tmp_path: Path
) -> None:
    async with game_arena(tmp_path, pg_database, robots=1) as arena:
        player, _ = await _running(arena)
        game_id = (await arena.game())["game_id"]
        port = arena.camera.port
        await arena.camera.stop()
        told = await player.wait(
            "camera", lambda m: m["camera"] == "top" and m["status"] != "ok", 15
        )
        assert told["status"] in ("offline", "connecting")
        await asyncio.sleep(1.0)
        game = await arena.game()
        assert game["state"] == "running" and game["game_id"] == game_id
        assert game["players"][0]["alive"]
        # The phone is back on the same address: the pipeline reconnects by itself.
        player.received.pop("camera")
        await arena.camera.start(port)
        await player.wait("camera", lambda m: m["camera"] == "top" and m["status"] == "ok", 30)
        game = await arena.game()
        assert game["state"] == "running" and game["game_id"] == game_id


async def test_database_down_at_game_over_the_row_lands_once_later(
    pg_cluster: EmbeddedPostgres, pg_database: str, tmp_path: Path
) -> None:
    async with game_arena(tmp_path, pg_database, robots=1) as arena:
        store = arena.live.app[STORE]
        store._backoff.initial = store._backoff._next = 0.2  # retry soon in this test
        player, console = await _running(arena)
        await pg_cluster.stop()
        try:
            assert await console.call("stop", namespace="/operator") == {"ok": True}
            over = await player.wait("game_over")
            await eventually(lambda: store.outbox_pending == 1, timeout_s=10)
            status, body = await player.post("/api/register", {"nickname": "Dee"})
            assert status == 200, body
            assert store.outbox_pending == 2
        finally:
            await pg_cluster.start()
        await eventually(lambda: store.outbox_pending == 0, timeout_s=20)
        conn = await asyncpg.connect(pg_database)
        try:
            games = await conn.fetchval(
                "SELECT count(*) FROM games WHERE id = $1", uuid.UUID(over["game_id"])
            )
            names = await conn.fetch("SELECT nickname FROM high_scores")
        finally:
            await conn.close()
        assert games == 1 and [r["nickname"] for r in names] == ["Dee"]


async def test_a_reload_mid_game_keeps_the_robot_and_the_game(
    pg_database: str, tmp_path: Path
) -> None:
    async with game_arena(tmp_path, pg_database, robots=2) as arena:
        player, _ = await _running(arena)
        first = player.received["welcome"][0]
        await player.clients[0].disconnect()
        await asyncio.sleep(0.3)  # a few ticks away
        # The reload: Start again (the same cookie) and a new /game connection.
        again = await player.start()
        assert (again["robot"], again["player"]) == (first["robot"], first["player"])
        player.received.clear()
        await player.connect("/game")
        welcome = await player.wait("welcome")
        assert welcome["player"] == first["player"]
        assert welcome["summary"]["game_id"] == (await arena.game())["game_id"]
        assert welcome["summary"]["state"] == "running"
        await player.wait(
            "events",
            lambda b: any(e["type"] == "player_back" and e["player"] == first["player"] for e in b),
        )


async def test_a_client_that_is_behind_skips_snapshots_but_not_events(
    pg_database: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    async with game_arena(tmp_path, pg_database, robots=2) as arena:
        slow, fast = await arena.browser(), await arena.browser()
        clients = []
        for browser in (slow, fast):
            await browser.start()
            clients.append(await browser.connect("/game"))
            await browser.wait("welcome")
        slow_sid = clients[0].get_sid(namespace="/game")
        # The slow browser's queue is reported full (as engine.io's would be for one that stopped
        # reading); everything else about the server is real.
        monkeypatch.setattr(
            game_push, "backlog", lambda sio, sid, ns: 100 if sid == slow_sid else 0
        )
        await asyncio.sleep(1.0)  # what was already on its way arrives
        before = {b: len(b.received.get("snapshot", [])) for b in (slow, fast)}
        console = await (await arena.browser()).connect(
            "/operator", cookie=await operator_cookie(arena.base_url)
        )
        assert await console.call("start", namespace="/operator") == {"ok": True}
        for browser in (slow, fast):
            await browser.wait("events", lambda b: any(e["type"] == "game_started" for e in b))
        await eventually(lambda: len(fast.received.get("snapshot", [])) - before[fast] >= 10, 20.0)
        # None sent to it since (one already on its way on a busy machine at most).
        assert len(slow.received.get("snapshot", [])) <= before[slow] + 1
        monkeypatch.undo()
        await eventually(lambda: len(slow.received.get("snapshot", [])) > before[slow] + 3, 15.0)
