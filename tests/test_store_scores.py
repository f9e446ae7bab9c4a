"""The Store facade against real PostgreSQL: recording, top N, today vs all time, statistics."""

from __future__ import annotations

import uuid
from datetime import UTC, datetime, timedelta
from pathlib import Path

import asyncpg
import pytest

from arena.store import GameResult, MigrationError, Store


def game(players: int, score: int, rounds: int = 3, ended: datetime | None = None) -> GameResult:
    """A finished game ending at `ended` (default: now)."""
    ended = ended or datetime.now(UTC)
    return GameResult(
        id=uuid.uuid4(),
        started_at=ended - timedelta(minutes=4),
        ended_at=ended,
        players=players,
        rounds_reached=rounds,
        score=score,
        robots=tuple(f"robot{i}" for i in range(players)),
    )


@pytest.fixture
async def store(pg_database: str, tmp_path: Path):
    """A Store on a fresh database."""
    opened = await Store.open(pg_database, tmp_path / "data")
    yield opened
    await opened.close()


async def test_top_scores_are_per_player_count_best_first(store: Store) -> None:
    for players, score, name in [(1, 300, "solo_b"), (1, 900, "solo_a"), (2, 5000, "duo")]:
        await store.record_game(game(players, score), name)
    await store.record_game(game(1, 10_000))  # no nickname: statistics only, not on the board
    solo = await store.top_scores(1)
    assert [(row.nickname, row.score, row.players) for row in solo] == [
        ("solo_a", 900, 1),
        ("solo_b", 300, 1),
    ]
    assert [row.nickname for row in await store.top_scores(2)] == ["duo"]
    assert await store.top_scores(3) == []
    assert [row.nickname for row in await store.top_scores(1, limit=1)] == ["solo_a"]


async def test_equal_scores_rank_the_earlier_game_first(store: Store) -> None:
    now = datetime.now(UTC)
    await store.record_game(game(1, 500, ended=now - timedelta(minutes=1)), "second")
    await store.record_game(game(1, 500, ended=now - timedelta(minutes=30)), "first")
    assert [row.nickname for row in await store.top_scores(1)] == ["first", "second"]


async def test_today_counts_games_since_local_midnight_only(store: Store) -> None:
    now = datetime.now(UTC)
    await store.record_game(game(2, 9999, ended=now - timedelta(days=2)), "old_champ")
    await store.record_game(game(2, 100, ended=now), "today")
    all_time = [row.nickname for row in await store.top_scores(2)]
    today = [row.nickname for row in await store.top_scores(2, today=True)]
    assert all_time == ["old_champ", "today"]
    assert today == ["today"]
    entry = (await store.top_scores(2, today=True))[0]
    assert abs((entry.created_at - now).total_seconds()) < 1  # the game's end, not insert time


async def test_statistics_overall_and_per_player_count(store: Store) -> None:
    empty = await store.statistics()
    assert (empty.games_played, empty.average_score, empty.highest_round) == (0, None, None)
    for players, score, rounds in [(1, 100, 2), (1, 300, 6), (3, 800, 9)]:
        await store.record_game(game(players, score, rounds))
    overall = await store.statistics()
    assert overall.games_played == 3
    assert overall.average_score == pytest.approx(400.0)
    assert overall.highest_score == 800
    assert overall.average_round == pytest.approx(17 / 3)
    assert overall.highest_round == 9
    solo = await store.statistics(1)
    assert (solo.players, solo.games_played, solo.highest_score) == (1, 2, 300)
    assert solo.average_round == pytest.approx(4.0)
    assert (await store.statistics(5)).games_played == 0
    # Games that never left round 1 are counted apart, outside every figure.
    for players, score, rounds in [(1, 5000, 1), (3, 9000, 0)]:
        await store.record_game(game(players, score, rounds))
    overall = await store.statistics()
    assert (overall.games_played, overall.highest_score, overall.round_one_games) == (3, 800, 2)
    assert overall.average_score == pytest.approx(400.0)
    assert (await store.statistics(1)).round_one_games == 1


async def test_recording_the_same_game_twice_stores_it_once(store: Store, pg_database: str) -> None:
    result = game(2, 700)
    await store.record_game(result, "twice")
    await store.record_game(result, "twice")
    await store.record_game(result, "renamed")  # the board keeps the first entry of a game
    assert [row.nickname for row in await store.top_scores(2)] == ["twice"]
    assert (await store.statistics()).games_played == 1


@pytest.mark.parametrize(
    "nickname",
    [
        "x'); DROP TABLE games;--",
        "' OR '1'='1",
        "$1; SELECT pg_sleep(5)",
        'Robert"); --',
        "🧟‍♀️ Zoë \\n",
    ],
)
async def test_sql_injection_attempts_are_stored_verbatim(
    store: Store, pg_database: str, nickname: str
) -> None:
    await store.record_game(game(1, 42), f"  {nickname} ")
    rows = await store.top_scores(1)
    assert [row.nickname for row in rows] == [nickname]
    conn = await asyncpg.connect(pg_database)
    try:
        assert await conn.fetchval("SELECT count(*) FROM games") == 1
    finally:
        await conn.close()


@pytest.mark.parametrize("nickname", ["", "   ", "y" * 25, "bell\x07", "two\nlines"])
async def test_bad_nicknames_raise_and_write_nothing(store: Store, nickname: str) -> None:
    with pytest.raises(ValueError, match="nickname"):
        await store.record_game(game(1, 42), nickname)
    assert (await store.statistics()).games_played == 0
    assert store.outbox_pending == 0


async def test_out_of_range_queries_are_refused(store: Store) -> None:
    with pytest.raises(ValueError, match="players: 0"):
        await store.top_scores(0)
    with pytest.raises(ValueError, match="limit: 0"):
        await store.top_scores(1, limit=0)
    with pytest.raises(ValueError, match="players: 11"):
        await store.statistics(11)
    assert await store.database_status() == "ok"


async def test_open_refuses_a_database_from_a_newer_version(
    pg_database: str, tmp_path: Path
) -> None:
    first = await Store.open(pg_database, tmp_path)
    await first.close()
    conn = await asyncpg.connect(pg_database)
    try:
        await conn.execute(
            "INSERT INTO schema_migrations (version, name) VALUES (42, 'from_future')"
        )
    finally:
        await conn.close()
    with pytest.raises(MigrationError, match="042_from_future"):
        await Store.open(pg_database, tmp_path)


async def test_open_fails_loudly_on_a_database_that_does_not_exist(
    pg_cluster, tmp_path: Path
) -> None:
    # Reachable but wrong is a configuration error, not an outage to wait out.
    with pytest.raises(asyncpg.InvalidCatalogNameError):
        await Store.open(pg_cluster.dsn("no_such_database"), tmp_path)
