"""Benchmark of the score store on a throwaway embedded cluster; prints one JSON object."""

from __future__ import annotations

import asyncio
import json
import logging
import shutil
import statistics
import tempfile
import time
import uuid
from datetime import UTC, datetime, timedelta
from pathlib import Path

from arena.model.backoff import Backoff
from arena.store import EmbeddedPostgres, GameResult, Store

GAMES = 2000
QUERIES = 200


def _game(index: int) -> GameResult:
    """A plausible finished game; scores spread over player counts and days."""
    ended = datetime.now(UTC) - timedelta(hours=index % 72)
    return GameResult(
        id=uuid.uuid4(),
        started_at=ended - timedelta(minutes=5),
        ended_at=ended,
        players=1 + index % 4,
        rounds_reached=index % 17,
        score=(index * 7919) % 50_000,
        robots=("ide1202", "ide1203"),
    )


def _ms(samples: list[float]) -> dict[str, float]:
    """p50/p99/max of durations in seconds, as milliseconds."""
    ordered = sorted(samples)
    return {
        "p50_ms": round(statistics.median(ordered) * 1e3, 3),
        "p99_ms": round(ordered[int(len(ordered) * 0.99) - 1] * 1e3, 3),
        "max_ms": round(ordered[-1] * 1e3, 3),
    }


async def _timed(action, count: int) -> list[float]:
    """Run `action(i)` `count` times sequentially; each duration in seconds."""
    samples = []
    for index in range(count):
        began = time.perf_counter()
        await action(index)
        samples.append(time.perf_counter() - began)
    return samples


async def main(root: Path) -> dict:
    """Cluster lifecycle, write and read latencies, and the outbox path, under `root`."""
    report: dict = {"benchmark": "store", "games": GAMES, "queries": QUERIES}
    cluster = EmbeddedPostgres(root / "postgres")
    try:
        began = time.perf_counter()
        dsn = await cluster.start()
        report["cluster_first_start_s"] = round(time.perf_counter() - began, 3)
        began = time.perf_counter()
        await cluster.stop()
        report["cluster_stop_s"] = round(time.perf_counter() - began, 3)
        began = time.perf_counter()
        dsn = await cluster.start()
        report["cluster_restart_s"] = round(time.perf_counter() - began, 3)

        store = await Store.open(dsn, root / "data", backoff=Backoff(0.05, 0.5))
        games = [_game(i) for i in range(GAMES)]
        writes = await _timed(lambda i: store.record_game(games[i], f"player{i}"), GAMES)
        report["record_game"] = _ms(writes) | {"per_s": round(GAMES / sum(writes), 1)}
        top = await _timed(lambda i: store.top_scores(1 + i % 4, 10), QUERIES)
        report["top_scores_all_time"] = _ms(top)
        today = await _timed(lambda i: store.top_scores(1 + i % 4, 10, today=True), QUERIES)
        report["top_scores_today"] = _ms(today)
        stats = await _timed(lambda i: store.statistics(None if i % 2 else 1 + i % 4), QUERIES)
        report["statistics"] = _ms(stats)

        await cluster.stop()
        down = [_game(GAMES + i) for i in range(100)]
        await store.record_game(down[0], "first_down")  # discovers the outage
        appends = await _timed(lambda i: store.record_game(down[i + 1], "down"), len(down) - 1)
        report["record_game_db_down_outbox"] = _ms(appends)
        began = time.perf_counter()
        await cluster.start()
        for _ in range(3000):  # polls for at most 30 s
            if not store.outbox_pending:
                break
            await asyncio.sleep(0.01)
        report["outbox_drain_after_restart_s"] = round(time.perf_counter() - began, 3)
        report["outbox_entries_drained"] = len(down)
        await store.close()
        await cluster.stop()
    finally:
        await cluster.stop()
    return report


if __name__ == "__main__":
    logging.basicConfig(level=logging.ERROR)  # the outage below logs a warning per game
    bench_root = Path(tempfile.mkdtemp(prefix="arena-bench-"))
    bench_root.chmod(0o711)  # the server may run as the `postgres` user
    try:
        print(json.dumps(asyncio.run(main(bench_root)), indent=2))
    finally:
        shutil.rmtree(bench_root, ignore_errors=True)
