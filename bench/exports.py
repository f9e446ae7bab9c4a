"""Benchmark of `GET /api/games.csv`'s export and of the boards with hidden names and resets, on a
throwaway embedded cluster; prints one JSON object.

The export is measured as the route runs it (the store's cursor batches, each made CSV), with
Python's allocations traced: their peak stays near one batch however many games there are.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import shutil
import statistics
import tempfile
import time
import tracemalloc
from pathlib import Path

import asyncpg

from arena.http.exports import csv_lines
from arena.store import EmbeddedPostgres, Store
from arena.store.export import GAME_COLUMNS

_FILL = """
INSERT INTO games (id, started_at, ended_at, players, rounds_reached, score, robots)
SELECT gen_random_uuid(), now() - i * interval '1 s' - interval '5 min', now() - i * interval '1 s',
       1 + i % 4, i % 17, (i * 7919) % 50000, ARRAY['ide1202', 'ide1203']
FROM generate_series(1, $1) AS i;
INSERT INTO high_scores (game_id, nickname, score, players, created_at)
SELECT id, 'player' || (score % 5000), score, players, ended_at FROM games;
"""


async def _export(store: Store) -> dict:
    """One whole export timed, its size, then one more with Python's allocations traced (which
    slows it down severalfold): their peak."""
    size = 0

    async def write(rows) -> None:
        nonlocal size
        size += len(csv_lines(rows))

    began = time.perf_counter()
    size += len(csv_lines([GAME_COLUMNS]))
    count = await store.each_game_batch(write)
    elapsed = time.perf_counter() - began

    async def convert(rows) -> None:
        csv_lines(rows)

    tracemalloc.start()
    await store.each_game_batch(convert)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {
        "rows": count,
        "seconds": round(elapsed, 3),
        "rows_per_s": round(count / elapsed),
        "csv_mb": round(size / 1e6, 2),
        "python_peak_mb": round(peak / 1e6, 2),
    }


async def _top_ms(store: Store, count: int = 100) -> float:
    """The median time of a board query (all time, player counts 1-4)."""
    samples = []
    for index in range(count):
        began = time.perf_counter()
        await store.top_scores(1 + index % 4, 10)
        samples.append(time.perf_counter() - began)
    return round(statistics.median(samples) * 1e3, 3)


async def main(root: Path, games: int) -> dict:
    """Fill `games` games (each on the board), export them, then time the boards."""
    report: dict = {"benchmark": "exports", "games": games}
    cluster = EmbeddedPostgres(root / "postgres")
    dsn = await cluster.start()
    try:
        store = await Store.open(dsn, root / "data")
        try:
            conn = await asyncpg.connect(dsn)
            try:
                await conn.execute(_FILL.replace("$1", str(int(games))))
                await conn.execute("ANALYZE")
            finally:
                await conn.close()
            report["export"] = await _export(store)
            report["top_scores_p50_ms"] = await _top_ms(store)
            for index in range(1000):
                await store.hide_nickname(f"player{index}", "bench")
            await store.reset_board(2, "bench")
            report["top_scores_p50_ms_1000_hidden_one_reset"] = await _top_ms(store)
        finally:
            await store.close()
    finally:
        await cluster.stop()
    return report


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--games", type=int, default=100_000)
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    folder = Path(tempfile.mkdtemp(prefix="arena-bench-exports-"))
    folder.chmod(0o755)  # the embedded cluster's user walks into it
    try:
        print(json.dumps(asyncio.run(main(folder, args.games))))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
