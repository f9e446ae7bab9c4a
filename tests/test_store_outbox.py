"""Nothing lost while PostgreSQL is down: the outbox, its replay, and the embedded default."""

from __future__ import annotations

import shutil
import uuid
from datetime import UTC, datetime, timedelta
from pathlib import Path

import asyncpg
import pytest

from arena.model.backoff import Backoff
from arena.store import EmbeddedPostgres, GameResult, Store, StoreUnavailable
from tests.pg import make_temp_root
from tests.polling import eventually

FAST_RETRY = Backoff(0.05, 0.5)


def game(score: int, players: int = 2) -> GameResult:
    """A game that ended just now."""
    ended = datetime.now(UTC)
    return GameResult(uuid.uuid4(), ended - timedelta(minutes=3), ended, players, 5, score, ("a",))


async def stored_counts(dsn: str, ids: list[uuid.UUID]) -> tuple[list[int], int]:
    """How often each game id is stored, and how many high scores those games have."""
    conn = await asyncpg.connect(dsn)
    try:
        counts = [await conn.fetchval("SELECT count(*) FROM games WHERE id = $1", i) for i in ids]
        scores = await conn.fetchval(
            "SELECT count(*) FROM high_scores WHERE game_id = ANY($1::uuid[])", ids
        )
        return counts, scores
    finally:
        await conn.close()


async def test_games_recorded_while_the_database_is_stopped_arrive_exactly_once(
    pg_cluster: EmbeddedPostgres, pg_database: str, tmp_path: Path
) -> None:
    store = await Store.open(pg_database, tmp_path, backoff=FAST_RETRY)
    try:
        assert await store.database_status() == "ok"
        await pg_cluster.stop()
        games = [game(100), game(200), game(300)]
        for result, nickname in zip(games, ["ann", None, "cy"], strict=True):
            await store.record_game(result, nickname)  # must not raise
        assert store.outbox_pending == 3
        assert await store.database_status() == "down"
        assert len((tmp_path / "outbox.jsonl").read_text().splitlines()) == 3
        with pytest.raises(StoreUnavailable):
            await store.top_scores(2)
        await pg_cluster.start()
        await eventually(lambda: store.outbox_pending == 0, timeout_s=10.0)
        assert await stored_counts(pg_database, [g.id for g in games]) == ([1, 1, 1], 2)
        assert not (tmp_path / "outbox.jsonl").exists()
        assert await store.database_status() == "ok"
        assert [s.nickname for s in await store.top_scores(2)] == ["cy", "ann"]
    finally:
        await store.close()


async def test_store_opens_down_on_an_unreachable_url_and_catches_up(
    pg_cluster: EmbeddedPostgres, pg_database: str, tmp_path: Path
) -> None:
    await pg_cluster.stop()
    store = await Store.open(pg_database, tmp_path, backoff=FAST_RETRY)
    try:
        assert await store.database_status() == "down"
        games = [game(10), game(20), game(30)]
        for result in games:
            await store.record_game(result, "late")
        assert store.outbox_pending == 3
        await pg_cluster.start()
        await eventually(lambda: store.outbox_pending == 0, timeout_s=10.0)
        assert await stored_counts(pg_database, [g.id for g in games]) == ([1, 1, 1], 3)
        assert (await store.statistics(2)).games_played == 3  # migrated once it was reachable
    finally:
        await store.close()


async def test_replaying_an_outbox_after_a_crash_does_not_duplicate(
    pg_cluster: EmbeddedPostgres, pg_database: str, tmp_path: Path
) -> None:
    outbox = tmp_path / "outbox.jsonl"
    games = [game(1), game(2), game(3)]
    await pg_cluster.stop()
    first = await Store.open(pg_database, tmp_path, backoff=FAST_RETRY)
    for result in games:
        await first.record_game(result, "dup")
    await first.close()  # pending entries stay on disk
    saved = outbox.read_text()
    await pg_cluster.start()

    second = await Store.open(pg_database, tmp_path, backoff=FAST_RETRY)
    try:
        await eventually(lambda: second.outbox_pending == 0, timeout_s=10.0)
    finally:
        await second.close()
    assert await stored_counts(pg_database, [g.id for g in games]) == ([1, 1, 1], 3)

    # A crash between the database commit and the compaction leaves the old file behind,
    # here with a torn line from a crash in the middle of an append.
    outbox.write_text(saved + '{"v":1,"id":"c0ffee')
    third = await Store.open(pg_database, tmp_path, backoff=FAST_RETRY)
    try:
        assert third.outbox_rejected == 1
        await eventually(lambda: third.outbox_pending == 0, timeout_s=10.0)
    finally:
        await third.close()
    assert await stored_counts(pg_database, [g.id for g in games]) == ([1, 1, 1], 3)
    assert (tmp_path / "outbox.rejected.jsonl").read_text() == '{"v":1,"id":"c0ffee\n'
    assert not outbox.exists()


async def test_embedded_default_keeps_scores_across_restarts() -> None:
    root = make_temp_root("arena-store-")
    try:
        store = await Store.open(None, root / ".arena")
        try:
            await store.record_game(game(4242, players=1), "keeper")
            assert await store.database_status() == "ok"
            cluster_pid = EmbeddedPostgres(root / ".arena" / "postgres").postmaster_pid
        finally:
            await store.close()
        assert cluster_pid is not None
        assert not (root / ".arena" / "postgres" / "postmaster.pid").exists()

        reopened = await Store.open(None, root / ".arena")
        try:
            top = await reopened.top_scores(1)
            assert [(s.nickname, s.score) for s in top] == [("keeper", 4242)]
        finally:
            await reopened.close()
    finally:
        shutil.rmtree(root, ignore_errors=True)


async def test_a_result_the_database_refuses_for_good_is_set_aside(
    pg_database: str, tmp_path: Path
) -> None:
    store = await Store.open(pg_database, tmp_path, backoff=FAST_RETRY)
    try:
        conn = await asyncpg.connect(pg_database)
        try:  # a stricter schema than the code expects: this game can never be written
            await conn.execute("ALTER TABLE games ADD CONSTRAINT tiny CHECK (score < 1000)")
        finally:
            await conn.close()
        refused, fine = game(5000), game(10)
        await store.record_game(refused, "big")  # logged, kept, never raised
        await store.record_game(fine, "small")
        await eventually(lambda: store.outbox_pending == 0, timeout_s=10.0)
        assert store.outbox_rejected == 1
        assert await stored_counts(pg_database, [refused.id, fine.id]) == ([0, 1], 1)
        kept = (tmp_path / "outbox.rejected.jsonl").read_text()
        assert str(refused.id) in kept and str(fine.id) not in kept
    finally:
        await store.close()
