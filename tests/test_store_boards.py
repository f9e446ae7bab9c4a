"""Hiding nicknames and resetting boards in real PostgreSQL: boards change, games never do."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest

from arena.store import Store
from tests.test_store_scores import game

OPERATOR = "operator 127.0.0.1 (session 1a2b3c4d)"


@pytest.fixture
async def store(pg_database: str, tmp_path: Path):
    opened = await Store.open(pg_database, tmp_path / "data")
    yield opened
    await opened.close()


async def names(store: Store, players: int = 1, today: bool = False) -> list[str]:
    return [row.nickname for row in await store.top_scores(players, today=today)]


async def test_a_hidden_nickname_leaves_every_board_and_comes_back(store: Store) -> None:
    for players, score, nickname in [(1, 900, "Rude"), (1, 500, "ada"), (2, 700, "rude")]:
        await store.record_game(game(players, score), nickname)
    assert await store.hide_nickname("RUDE", OPERATOR) is True
    assert await store.hide_nickname("rude", OPERATOR) is False  # hidden already
    assert await names(store) == ["ada"]
    assert await names(store, today=True) == ["ada"]
    assert await names(store, 2) == []
    await store.record_game(game(1, 2000), "rUdE")  # a later entry under it is hidden too
    assert await names(store) == ["ada"]
    stats = await store.statistics()
    assert stats.games_played == 4 and stats.highest_score == 2000  # games are untouched
    state = await store.board_state()
    assert [(h["nickname"], h["hidden_by"]) for h in state["hidden"]] == [("RUDE", OPERATOR)]
    assert await store.show_nickname("rude", OPERATOR) is True
    assert await store.show_nickname("rude", OPERATOR) is False
    assert await names(store) == ["rUdE", "Rude", "ada"]
    log = (await store.board_state())["log"]
    assert [(line.action, line.nickname, line.by_whom) for line in log] == [
        ("show", "RUDE", OPERATOR),
        ("hide", "RUDE", OPERATOR),
    ]


async def test_a_reset_board_starts_empty_and_fills_with_new_games(store: Store) -> None:
    old = datetime.now(UTC) - timedelta(seconds=5)
    await store.record_game(game(1, 900, ended=old), "before1")
    await store.record_game(game(2, 800, ended=old), "before2")
    await store.reset_board(1, OPERATOR)
    assert await names(store) == []
    assert await names(store, 2) == ["before2"]  # another player count keeps its board
    await store.record_game(game(1, 100), "after")
    assert await names(store) == ["after"]
    await store.reset_board(None, OPERATOR)  # every board
    assert await names(store) == [] and await names(store, 2) == []
    assert (await store.statistics()).games_played == 3
    log = (await store.board_state())["log"]
    assert [(line.action, line.players) for line in log] == [("reset", None), ("reset", 1)]


@pytest.mark.parametrize(
    ("call", "error"),
    [
        (lambda s: s.reset_board(0, OPERATOR), "players must be 1-10"),
        (lambda s: s.reset_board(True, OPERATOR), "players must be 1-10"),
        (lambda s: s.hide_nickname("", OPERATOR), "nickname is empty"),
        (lambda s: s.hide_nickname("x" * 25, OPERATOR), "at most 24"),
        (lambda s: s.hide_nickname("bob", ""), "who did it"),
    ],
)
async def test_bad_board_changes_are_refused_before_the_database(
    store: Store, call, error: str
) -> None:
    with pytest.raises(ValueError, match=error):
        await call(store)
    assert (await store.board_state())["log"] == []
