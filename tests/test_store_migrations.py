"""Migrations against a real PostgreSQL database: fresh, repeated, refused, rolled back."""

from __future__ import annotations

import asyncio
from pathlib import Path

import asyncpg
import pytest

from arena.store.errors import MigrationError
from arena.store.migrations import SQL_DIR, apply_migrations, load_migrations


async def _tables(conn: asyncpg.Connection) -> set[str]:
    rows = await conn.fetch("SELECT tablename FROM pg_tables WHERE schemaname = 'public'")
    return {row["tablename"] for row in rows}


async def test_empty_database_gets_every_migration_then_nothing_on_a_second_run(
    pg_database: str,
) -> None:
    conn = await asyncpg.connect(pg_database)
    try:
        applied = await apply_migrations(conn)
        assert [m.version for m in applied] == [m.version for m in load_migrations(SQL_DIR)]
        assert {"games", "high_scores", "schema_migrations"} <= await _tables(conn)
        recorded = await conn.fetch("SELECT version, name FROM schema_migrations ORDER BY 1")
        assert (recorded[0]["version"], recorded[0]["name"]) == (1, "init")
        assert await apply_migrations(conn) == []
        assert await conn.fetchval("SELECT count(*) FROM schema_migrations") == len(recorded)
    finally:
        await conn.close()


async def test_schema_constraints_hold_in_the_database(pg_database: str) -> None:
    conn = await asyncpg.connect(pg_database)
    try:
        await apply_migrations(conn)
        insert = (
            "INSERT INTO games (id, started_at, ended_at, players, rounds_reached, score) "
            "VALUES (gen_random_uuid(), now(), now(), $1, 1, $2)"
        )
        with pytest.raises(asyncpg.CheckViolationError):
            await conn.execute(insert, 11, 10)
        with pytest.raises(asyncpg.CheckViolationError):
            await conn.execute(insert, 2, -5)
        game = await conn.fetchval(insert + " RETURNING id", 2, 10)
        with pytest.raises(asyncpg.CheckViolationError):
            await conn.execute(
                "INSERT INTO high_scores (game_id, nickname, score, players) VALUES ($1, $2, 1, 2)",
                game,
                "x" * 25,
            )
        # Told to avoid full scans, the planner must serve top-N in index order, without a sort.
        await conn.execute("SET enable_seqscan = off")
        await conn.execute("SET enable_bitmapscan = off")
        plan = "\n".join(
            r[0]
            for r in await conn.fetch(
                "EXPLAIN SELECT * FROM high_scores WHERE players = 2 "
                "ORDER BY score DESC, created_at LIMIT 10"
            )
        )
        assert "high_scores_top_idx" in plan
        assert "Sort" not in plan
    finally:
        await conn.close()


async def test_a_migration_the_code_does_not_know_is_refused(pg_database: str) -> None:
    conn = await asyncpg.connect(pg_database)
    try:
        await apply_migrations(conn)
        await conn.execute("INSERT INTO schema_migrations (version, name) VALUES (999, 'future')")
        with pytest.raises(MigrationError, match="999_future, which this code does not know"):
            await apply_migrations(conn)
    finally:
        await conn.close()


async def test_a_failing_migration_is_rolled_back_whole(pg_database: str, tmp_path: Path) -> None:
    (tmp_path / "001_first.sql").write_text("CREATE TABLE first (id int);")
    (tmp_path / "002_broken.sql").write_text(
        "CREATE TABLE half_done (id int);\nALTER TABLE no_such_table ADD COLUMN x int;"
    )
    conn = await asyncpg.connect(pg_database)
    try:
        with pytest.raises(MigrationError, match=r"002_broken\.sql failed and was rolled back"):
            await apply_migrations(conn, tmp_path)
        assert await _tables(conn) == {"first", "schema_migrations"}
        assert await conn.fetchval("SELECT max(version) FROM schema_migrations") == 1
        (tmp_path / "002_broken.sql").write_text("CREATE TABLE half_done (id int);")
        assert [m.version for m in await apply_migrations(conn, tmp_path)] == [2]
    finally:
        await conn.close()


async def test_concurrent_start_ups_apply_each_migration_once(pg_database: str) -> None:
    conns = [await asyncpg.connect(pg_database) for _ in range(3)]
    try:
        results = await asyncio.gather(*(apply_migrations(c) for c in conns))
        assert sorted(len(r) for r in results) == [0, 0, len(load_migrations(SQL_DIR))]
    finally:
        for conn in conns:
            await conn.close()


def test_a_checkout_reads_the_migrations_of_its_top_level_sql_folder() -> None:
    checkout_sql = Path(__file__).resolve().parent.parent / "sql"
    assert checkout_sql == SQL_DIR
    assert load_migrations()[0].sql == (checkout_sql / "001_init.sql").read_text()
