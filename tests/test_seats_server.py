"""Seats on the real game server, from distinct client addresses (127.0.0.2, 127.0.0.3, ...): one
seat per address (the machine's own 127.0.0.1 is not limited), a seat whose player never says
ready goes back, a kicked browser and its address wait, and the console shows who holds what."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

from arena.app.keys import SEATS
from tests.game_server_kit import Browser, GameArena, game_arena
from tests.operator_kit import operator_cookie
from tests.polling import eventually

LIMIT = "this address already holds 1 robot(s): at most 1 per address (game.max_seats_per_address)"


async def start_refused(browser: Browser) -> tuple[int, str, str | None]:
    """Press Start where it must fail: status, reason and Retry-After."""
    async with browser.http.post(f"{browser.base_url}/api/start", json={}) as response:
        body = await response.json()
        return response.status, body["error"], response.headers.get("Retry-After")


async def console(arena: GameArena) -> tuple[Browser, Any]:
    """The operator console's /operator connection (and its browser, which keeps the pushes)."""
    browser = await arena.browser()
    client = await browser.connect("/operator", cookie=await operator_cookie(arena.base_url))
    await browser.wait("snapshot")
    return browser, client


async def test_one_seat_per_address_and_the_console_shows_who_holds_which(
    pg_database: str, tmp_path: Path
) -> None:
    async with game_arena(tmp_path, pg_database, robots=3) as arena:
        before = time.time()
        first = await arena.browser("127.0.0.2")
        seat = await first.start()
        again = await arena.browser("127.0.0.2")  # fresh cookies, the same machine
        assert await start_refused(again) == (409, LIMIT, None)
        local = [await arena.browser("127.0.0.1") for _ in range(2)]
        robots = {seat["robot"]} | {(await browser.start())["robot"] for browser in local}
        assert robots == {"r1", "r2", "r3"}  # the machine itself seats several players
        game = await first.connect("/game")
        assert await game.call("ready", namespace="/game") == {"ok": True}
        watcher, _ = await console(arena)

        def rows(message: dict[str, Any]) -> dict[str, dict[str, Any]]:
            return {row["robot"]: row for row in message["seats"]}

        def held(message: dict[str, Any]) -> bool:
            row = rows(message)[seat["robot"]]
            return row["ready"] and row["connected"]

        pushed = await watcher.wait("game", held)
        row = rows(pushed)[seat["robot"]]
        assert row["player"] == seat["player"] and row["address"] == "127.0.0.2"
        assert before - 1 <= row["since"] <= time.time() + 1
        others = [r for robot, r in rows(pushed).items() if robot != seat["robot"]]
        assert [(r["address"], r["ready"], r["connected"]) for r in others] == [
            ("127.0.0.1", False, False),
            ("127.0.0.1", False, False),
        ]
        await first.post("/api/leave")
        assert (await again.start())["robot"] == seat["robot"]  # the address's seat is free again


async def test_a_seat_whose_player_never_says_ready_goes_back(
    pg_database: str, tmp_path: Path
) -> None:
    async with game_arena(tmp_path, pg_database, robots=2) as arena:
        idle = await arena.browser("127.0.0.2")
        held = await idle.start()
        await idle.connect("/game")  # connected, never ready
        keen = await arena.browser("127.0.0.3")
        await keen.start()
        game = await keen.connect("/game")
        assert await game.call("ready", namespace="/game") == {"ok": True}
        # The wait shortened only now that the keen player is ready: on a loaded machine its own
        # claim-to-ready may take longer than a second, which is not what this test is about.
        seats = arena.live.app[SEATS]
        seats.rules = dataclasses.replace(seats.rules, ready_timeout_s=1.0)
        released = await idle.wait("released", timeout_s=20.0)
        assert released == {"reason": "not_ready"}
        status, reason, retry = await start_refused(idle)
        assert status == 429 and "game.kick_cooldown_s" in reason and int(retry or 0) >= 1
        newcomer = await arena.browser("127.0.0.4")
        assert (await newcomer.start())["robot"] == held["robot"]
        assert (await keen.get("/api/player"))[1]["seat"] is not None  # ready: kept


async def test_a_kicked_browser_and_its_address_wait_before_they_claim_again(
    pg_database: str, tmp_path: Path
) -> None:
    async with game_arena(tmp_path, pg_database, robots=2) as arena:
        _, operator = await console(arena)
        kicked = await arena.browser("127.0.0.2")
        seat = await kicked.start()
        await kicked.connect("/game")
        await kicked.wait("welcome")
        ack = await operator.call("kick", {"player": seat["player"]}, namespace="/operator")
        assert ack == {"ok": True}
        await kicked.wait("released", lambda m: m["reason"] == "kicked")
        for browser in (kicked, await arena.browser("127.0.0.2")):  # it, and fresh cookies
            status, reason, retry = await start_refused(browser)
            assert status == 429 and "game.kick_cooldown_s" in reason
            assert 50 <= int(retry or 0) <= 60
        other = await arena.browser("127.0.0.3")
        assert (await other.start())["robot"] == seat["robot"]
        # On the machine itself only the kicked browser waits, not every local player.
        local = await arena.browser("127.0.0.1")
        mine = await local.start()
        ack = await operator.call("kick", {"player": mine["robot"]}, namespace="/operator")
        assert ack == {"ok": True}
        await eventually(lambda: local.get("/api/player"), until=lambda r: r[1]["seat"] is None)
        assert (await start_refused(local))[0] == 429
        assert (await (await arena.browser("127.0.0.1")).start())["robot"] == mine["robot"]
