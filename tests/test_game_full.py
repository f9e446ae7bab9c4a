"""A whole game on the live server: bots press Start, play over `/game` until every one is out, the
row lands in PostgreSQL, the kiosk is pushed its new board, a nickname is registered once."""

from __future__ import annotations

import uuid
from pathlib import Path

import asyncpg
import pytest

from arena.sim.players.bots import Bot
from tests.game_server_kit import game_arena
from tests.operator_kit import operator_cookie
from tests.polling import eventually

pytestmark = [pytest.mark.slow, pytest.mark.timeout(180)]


async def test_bots_play_a_game_from_lobby_to_the_stored_row(
    pg_database: str, tmp_path: Path
) -> None:
    async with game_arena(tmp_path, pg_database, lives=1) as arena:
        kiosk = await arena.browser()
        await kiosk.connect("/kiosk")
        first_board = await kiosk.wait("scores")
        assert first_board == {"boards": {}, "statistics": first_board["statistics"]}
        assert first_board["statistics"]["games_played"] == 0

        bots = [Bot(arena.base_url, f"bot{i}") for i in range(2)]
        try:
            for bot in bots:
                await bot.start()
            assert {bot.robot for bot in bots} == {"r1", "r2"}
            running = await arena.wait_game(lambda g: g["state"] == "running", timeout_s=10)
            assert sorted(p["robot"] for p in running["players"]) == ["r1", "r2"]
            game_id = running["game_id"]
            over = await arena.wait_game(lambda g: g["state"] == "over", timeout_s=120)
            assert over["game_id"] == game_id and not any(p["alive"] for p in over["players"])
            # Every bot was told, and offered /register.
            for bot in bots:
                await eventually(lambda bot=bot: bot.stats.game_over is not None, timeout_s=20)
                assert bot.stats.game_over["game_id"] == game_id
                assert bot.stats.game_over["register"] == "/register"
                assert bot.stats.snapshots > 30
            drove = [c for sim in arena.robots.values() for c in sim.commands or ()]
            assert drove, "the bots' drive input reached the robots"

            # The kiosk is pushed its new board: the stored game triggers it (no kiosk polls).
            def counted(m: dict) -> int:  # a game that never left round 1 is counted apart
                stats = m.get("statistics") or {}
                return stats.get("games_played", 0) + stats.get("round_one_games", 0)

            board = await kiosk.wait("scores", lambda m: counted(m) == 1, 30)
            if over["round"] > 1:
                assert board["statistics"]["highest_score"] == over["score"]
            else:
                assert board["statistics"]["round_one_games"] == 1
        finally:
            for bot in bots:
                await bot.close()

        conn = await asyncpg.connect(pg_database)
        try:
            rows = await conn.fetch("SELECT * FROM games")
        finally:
            await conn.close()
        assert len(rows) == 1
        row = rows[0]
        assert row["id"] == uuid.UUID(game_id)
        assert (row["players"], row["score"]) == (2, over["score"])
        assert row["rounds_reached"] == over["round"] >= 1
        assert sorted(row["robots"]) == ["r1", "r2"]


async def test_register_one_nickname_per_game(pg_database: str, tmp_path: Path) -> None:
    async with game_arena(tmp_path, pg_database, robots=1) as arena:
        a = await arena.browser()
        await a.start()
        await a.connect("/game")
        await a.wait("welcome")
        status, body = await a.post("/api/register", {"nickname": "early"})
        assert status == 404 and "no finished game" in body["error"]
        status, body = await a.post("/api/register/decline", {})
        assert status == 404 and "no finished game to decline" in body["error"]
        operator = await arena.browser()
        console = await operator.connect("/operator", cookie=await operator_cookie(arena.base_url))
        assert await console.call("start", namespace="/operator") == {"ok": True}
        await arena.wait_game(lambda g: g["state"] == "running")
        assert await console.call("stop", namespace="/operator") == {"ok": True}
        over = await arena.wait_game(lambda g: g["state"] == "over")
        await a.wait("game_over")
        for nickname, reason in (
            ("", "nickname is empty"),
            ("x" * 25, "at most 24"),
            ("bad\x07bell", "control character"),
        ):
            status, body = await a.post("/api/register", {"nickname": nickname})
            assert status == 400 and reason in body["error"], nickname
        status, body = await a.post("/api/register", {"nickname": "  Ann  "})
        assert status == 200 and body == {
            "game_id": over["game_id"],
            "nickname": "Ann",
            "score": over["score"],
        }
        status, body = await a.post("/api/register", {"nickname": "Bob"})
        assert status == 409 and "already" in body["error"]
        status, body = await a.post("/api/register/decline", {})
        assert status == 409 and "already has its nickname" in body["error"]
        conn = await asyncpg.connect(pg_database)
        try:
            names = await conn.fetch("SELECT nickname FROM high_scores")
        finally:
            await conn.close()
        assert [r["nickname"] for r in names] == ["Ann"]
