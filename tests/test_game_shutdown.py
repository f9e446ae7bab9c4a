"""A server restart over the same PostgreSQL: the game running when the server stops is stored as
ended by the shutdown (its players told why), and the players of it and of a finished game that
had no nickname yet still register them afterwards."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import asyncpg

from arena.access.auth import COOKIE_NAME
from tests.game_server_kit import Browser, GameArena, game_arena
from tests.operator_kit import operator_cookie


async def play(arena: GameArena, browser: Browser) -> dict[str, Any]:
    """Start, say ready on /game once the player is in the lobby (a ready said before a
    finished game's lobby opens is forgotten) and wait until the game runs; the seat."""
    seat = await browser.start()
    await arena.wait_game(lambda g: g["state"] == "lobby" and len(g["players"]) == 1)
    game = await browser.connect("/game")
    await browser.wait("welcome")
    assert await game.call("ready", namespace="/game") == {"ok": True}
    await arena.wait_game(lambda g: g["state"] == "running" and len(g["players"]) == 1)
    return seat


def session_cookie(browser: Browser) -> str:
    """The browser's session cookie value."""
    return next(c.value for c in browser.http.cookie_jar if c.key == COOKIE_NAME)


async def test_a_restart_stores_the_running_game_and_both_games_can_still_be_registered(
    pg_database: str, tmp_path: Path
) -> None:
    # lives and countdown as in a real game; one robot: one player per game.
    async with game_arena(tmp_path, pg_database, robots=1) as arena:
        finished = await arena.browser("127.0.0.2")
        await play(arena, finished)
        console = await (await arena.browser()).connect(
            "/operator", cookie=await operator_cookie(arena.base_url)
        )
        assert await console.call("stop", namespace="/operator") == {"ok": True}  # all out
        first_id = (await arena.wait_game(lambda g: g["state"] == "over"))["game_id"]
        # The finished game's player does not register now; the next game runs at the stop.
        # Its browser is closed by this test, once it has read what the server said last.
        running = Browser(arena.base_url, "127.0.0.3")
        await arena.wait_game(lambda g: g["state"] == "over")
        await play(arena, running)
        second_id = (await arena.game())["game_id"]
        assert second_id != first_id
    try:
        told = await running.wait("game_over", timeout_s=30.0)
        assert (told["game_id"], told["reason"], told["register"]) == (
            second_id,
            "shutdown",
            "/register",
        )
    finally:
        await running.close()
    conn = await asyncpg.connect(pg_database)
    try:
        rows = await conn.fetch("SELECT id::text, ended_by, players FROM games ORDER BY ended_at")
    finally:
        await conn.close()
    assert [(r["id"], r["ended_by"], r["players"]) for r in rows] == [
        (first_id, "finished", 1),
        (second_id, "shutdown", 1),
    ]

    async with game_arena(tmp_path, pg_database, robots=1) as again:
        for before, game_id, ended_by, nickname in (
            (finished, first_id, "finished", "ada"),
            (running, second_id, "shutdown", "grace"),
        ):
            browser = await again.browser(before.address)
            browser.http.cookie_jar.update_cookies({COOKIE_NAME: session_cookie(before)})
            status, body = await browser.get("/api/player")
            assert status == 200 and body["seat"] is None
            assert body["last_game"]["game_id"] == game_id
            assert (body["last_game"]["registered"], body["last_game"]["ended_by"]) == (
                False,
                ended_by,
            )
            status, body = await browser.post("/api/register", {"nickname": nickname})
            assert (status, body["game_id"], body["nickname"]) == (200, game_id, nickname)
            status, body = await browser.post("/api/register", {"nickname": "twice"})
            assert status == 409, body
        stranger = await again.browser("127.0.0.4")
        status, body = await stranger.post("/api/register", {"nickname": "mallory"})
        assert status == 404, body
        status, board = await again.live.get_json("/api/highscores?players=1")
        assert status == 200
        assert sorted(e["nickname"] for e in board["scores"]) == ["ada", "grace"]
