"""A league: two arenas on one PostgreSQL, each game under its arena's name; each kiosk shows its
own boards and the league's; a game kept in the outbox while the database was away arrives once,
under its arena."""

from __future__ import annotations

import uuid
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import asyncpg
import pytest

from arena.store import GameResult, Store
from arena.store.models import Statistics
from tests.polling import eventually

pytestmark = pytest.mark.slow


def _game(score: int, players: int = 1) -> GameResult:
    ended = datetime.now(UTC) - timedelta(minutes=1)
    return GameResult(uuid.uuid4(), ended - timedelta(minutes=4), ended, players, 3, score, ("r1",))


async def test_two_arenas_share_a_league_and_keep_their_own_boards(
    pg_database: str, tmp_path: Path
) -> None:
    hall_a = await Store.open(pg_database, tmp_path / "a", arena="Hall A")
    hall_b = await Store.open(pg_database, tmp_path / "b", arena="Hall B")
    try:
        await hall_a.record_game(_game(500), "ada")
        await hall_a.record_game(_game(100), "bob")
        await hall_b.record_game(_game(900), "cy")
        await hall_b.record_game(_game(50, players=2), "dee")
        mine = [(r.nickname, r.arena) for r in await hall_a.top_scores(1)]
        assert mine == [("ada", "Hall A"), ("bob", "Hall A")]
        league = [(r.nickname, r.arena) for r in await hall_a.top_scores(1, league=True)]
        assert league == [("cy", "Hall B"), ("ada", "Hall A"), ("bob", "Hall A")]
        assert (await hall_b.statistics()).games_played == 2
        stats: Statistics = await hall_b.statistics(league=True)
        assert stats.games_played == 4 and stats.highest_score == 900
    finally:
        await hall_a.close()
        await hall_b.close()


async def test_a_game_kept_in_the_outbox_arrives_once_under_its_arena(
    pg_database: str, tmp_path: Path
) -> None:
    # The shared database is away when the game ends (a URL nothing listens on) ...
    away = "postgresql://arena@127.0.0.1:1/nothing"
    cut_off = await Store.open(away, tmp_path / "a", arena="Hall A")
    game = _game(777)
    try:
        await cut_off.record_game(game, "eve")
        assert cut_off.outbox_pending == 1
    finally:
        await cut_off.close()
    # ... and back when the arena starts again: the outbox delivers it, once, under its name.
    for _ in range(2):
        back = await Store.open(pg_database, tmp_path / "a", arena="Hall A")
        try:
            await eventually(lambda store=back: store.outbox_pending == 0, timeout_s=30)
        finally:
            await back.close()
    conn = await asyncpg.connect(pg_database)
    try:
        rows = await conn.fetch("SELECT arena, score FROM games WHERE id = $1", game.id)
        board = await conn.fetch(
            "SELECT arena, nickname FROM high_scores WHERE game_id = $1", game.id
        )
    finally:
        await conn.close()
    assert [tuple(r) for r in rows] == [("Hall A", 777)]
    assert [tuple(r) for r in board] == [("Hall A", "eve")]


@pytest.mark.browser
async def test_the_kiosk_shows_this_arenas_board_and_the_leagues(
    browser_page: object, pg_database: str, tmp_path: Path
) -> None:
    from aiohttp.test_utils import TestServer

    from arena.app import build_app
    from arena.app.keys import STORE
    from arena.config import parse_config

    other = await Store.open(pg_database, tmp_path / "b", arena="Hall B")
    try:
        await other.record_game(_game(900), "cy")
    finally:
        await other.close()
    config = parse_config(
        {"server": {"data_dir": str(tmp_path / "a")}, "league": {"arena": "Hall A"}},
        tmp_path / "arena.toml",
    )
    app = build_app(config, database_url=pg_database)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    page: Any = browser_page
    try:
        await app[STORE].record_game(_game(500), "ada")
        await page.set_viewport_size({"width": 1920, "height": 1080})
        await page.goto(str(server.make_url("/highscores")))
        await page.wait_for_selector("#league-boards li .arena")
        mine = await page.eval_on_selector_all(
            "#board-1 .all li .name", "r => r.map(e => e.textContent)"
        )
        assert mine == ["ada"]
        league = await page.eval_on_selector_all(
            ".league-count[data-players='1'] li",
            "rows => rows.map(r => [...r.children].map(c => c.textContent))",
        )
        assert league == [["cy", "Hall B", "900"], ["ada", "Hall A", "500"]]
        await page.screenshot(path=str(tmp_path / "league.png"))
        assert await page.evaluate("document.documentElement.scrollHeight") == 1080
    finally:
        await server.close()
