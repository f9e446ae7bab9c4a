"""`GET /api/games.csv`: every stored game, operator only, streamed, safe to open in a spreadsheet."""

from __future__ import annotations

import csv
import io
import uuid
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import asyncpg
import pytest
from aiohttp import ClientPayloadError, ClientSession

from arena.app.keys import STORE
from arena.http.exports import csv_lines, safe_cell
from arena.store import EmbeddedPostgres, GameResult
from arena.store.export import BATCH_ROWS, GAME_COLUMNS
from tests.http_kit import served_config, serving
from tests.operator_kit import operator_cookie


def test_cells_that_a_spreadsheet_would_run_are_neutralised() -> None:
    for hostile in ("=1+1", "+1", "-2", "@SUM(A1)", "\t=1", "\r=1", '=HYPERLINK("http://x")'):
        assert safe_cell(hostile) == "'" + hostile
    assert safe_cell("zed") == "zed"
    assert safe_cell("a=b") == "a=b"
    assert safe_cell(["r1", "=r2"]) == "r1 =r2"
    assert safe_cell(["-r1"]) == "'-r1"
    assert safe_cell(None) == ""
    assert safe_cell(-5) == -5  # a number stays a number
    stamp = datetime(2026, 12, 24, 23, 0, tzinfo=UTC)
    assert safe_cell(stamp) == "2026-12-24T23:00:00.000+00:00"
    text = csv_lines([("=cmd|' /C calc'!A0", 'say "hi", ok')]).decode()
    assert text == '\'=cmd|\' /C calc\'!A0,"say ""hi"", ok"\r\n'


async def test_games_csv_is_for_the_operator_and_lists_every_game(
    tmp_path: Path, pg_database: str
) -> None:
    async with serving(served_config(tmp_path), pg_database) as served:
        store = served.app[STORE]
        ended = datetime.now(UTC).replace(microsecond=0)
        named = GameResult(
            uuid.uuid4(), ended - timedelta(minutes=3), ended, 2, 4, 1250, ("r1", "r2")
        )
        await store.record_game(named, '=HYPERLINK("http://x.y")')
        plain = GameResult(uuid.uuid4(), ended, ended + timedelta(minutes=2), 1, 1, 40, ("r1",))
        await store.record_game(plain)
        # Enough games for several of the cursor's batches.
        conn = await asyncpg.connect(pg_database)
        try:
            await conn.execute(
                "INSERT INTO games (id, started_at, ended_at, players, rounds_reached, score)"
                " SELECT gen_random_uuid(), now() + i * interval '1 h', now() + i * interval '1 h',"
                " 1, 1, i FROM generate_series(1, $1) AS i",
                2 * BATCH_ROWS + 7,
            )
        finally:
            await conn.close()
        url = f"{served.url}/api/games.csv"
        async with ClientSession() as http:
            async with http.get(url) as anonymous:
                assert anonymous.status == 403
                assert "operator login required" in await anonymous.text()
            cookie = await operator_cookie(served.url)
            async with http.get(url, headers={"Cookie": cookie}) as response:
                assert response.status == 200
                assert response.headers["Content-Type"].startswith("text/csv")
                assert "attachment" in response.headers["Content-Disposition"]
                assert response.headers.get("Transfer-Encoding") == "chunked"  # streamed
                body = await response.text()
    rows = list(csv.reader(io.StringIO(body)))
    assert rows[0] == list(GAME_COLUMNS)
    assert len(rows) == 1 + 2 + 2 * BATCH_ROWS + 7
    by_id = {row[0]: dict(zip(GAME_COLUMNS, row, strict=True)) for row in rows[1:]}
    first = by_id[str(named.id)]
    assert first["nickname"] == "'" + '=HYPERLINK("http://x.y")'
    assert first["robots"] == "r1 r2"
    assert (first["players"], first["rounds_reached"], first["score"]) == ("2", "4", "1250")
    assert datetime.fromisoformat(first["ended_at"]) == ended
    assert by_id[str(plain.id)]["nickname"] == ""
    # Oldest first.
    ends = [datetime.fromisoformat(row[2]) for row in rows[1:]]
    assert ends == sorted(ends)


async def test_games_csv_is_a_503_while_the_database_is_away(
    tmp_path: Path, pg_cluster: EmbeddedPostgres, pg_database: str
) -> None:
    async with serving(served_config(tmp_path), pg_database) as served:
        cookie = await operator_cookie(served.url)
        await pg_cluster.stop()
        try:
            async with ClientSession() as http:
                url = f"{served.url}/api/games.csv"
                async with http.get(url, headers={"Cookie": cookie}) as response:
                    assert response.status == 503
                    assert response.content_type == "application/json"
                    assert "Content-Disposition" not in response.headers  # not a file
                    assert await response.json() == {"error": "database unavailable"}
        finally:
            await pg_cluster.start()


async def test_a_database_cut_mid_export_is_an_incomplete_response_not_a_short_csv(
    tmp_path: Path, pg_database: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    async with serving(served_config(tmp_path), pg_database) as served:
        conn = await asyncpg.connect(pg_database)
        try:
            await conn.execute(
                "INSERT INTO games (id, started_at, ended_at, players, rounds_reached, score)"
                " SELECT gen_random_uuid(), now(), now(), 1, 1, i FROM generate_series(1, $1) AS i",
                3 * BATCH_ROWS,
            )
            store = served.app[STORE]
            export = store.each_game_batch
            batches: list[int] = []

            async def cut_after_the_first_batch(write: Any) -> int:
                async def write_then_cut(rows: Any) -> None:
                    await write(rows)  # the header and the first batch are on their way
                    batches.append(len(rows))
                    if len(batches) == 1:  # the server's connections go, the export's too
                        await conn.execute(
                            "SELECT pg_terminate_backend(pid) FROM pg_stat_activity"
                            " WHERE datname = current_database() AND pid <> pg_backend_pid()"
                        )

                return await export(write_then_cut)

            monkeypatch.setattr(store, "each_game_batch", cut_after_the_first_batch)
            cookie = await operator_cookie(served.url)
            async with ClientSession() as http:
                url = f"{served.url}/api/games.csv"
                async with http.get(url, headers={"Cookie": cookie}) as response:
                    assert response.status == 200  # sent before the cut
                    with pytest.raises(ClientPayloadError):
                        await response.read()
        finally:
            await conn.close()
    assert batches == [BATCH_ROWS]
