"""The soak's figures: the server's memory and CPU, its log, the per-minute table, the game rows."""

from __future__ import annotations

import asyncio
import contextlib
import os
import re
import statistics
import time
from collections import Counter
from collections.abc import Callable
from datetime import datetime
from pathlib import Path
from typing import Any

import asyncpg

from bench.soak_clients import SlowReader, Watcher
from bench.soak_faults import SoakRun

PAGE = os.sysconf("SC_PAGE_SIZE")
TICKS = os.sysconf("SC_CLK_TCK")
COLUMNS = (
    ("min", 4), ("started", 8), ("ended", 6), ("rows", 5), ("rss_mb", 7), ("cpu_%", 6),
    ("load", 5), ("snap/s", 7), ("frames/s", 9), ("op/s", 6), ("state/s", 8), ("kiosk", 6),
    ("slow_kb/s", 10), ("errors", 7),
)  # fmt: skip


def proc_rss_cpu(pid: int) -> tuple[float, float] | None:
    """(RSS in MB, user+system CPU seconds) of process `pid`; None once it is gone."""
    try:
        statm = Path(f"/proc/{pid}/statm").read_text().split()
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(statm[1]) * PAGE / 2**20, (int(stat[11]) + int(stat[12])) / TICKS


def alive(pids: set[int]) -> list[int]:
    """Those of `pids` that still run."""
    return sorted(pid for pid in pids if Path(f"/proc/{pid}").exists())


def children_of(pid: int) -> set[int]:
    """Pids of the live processes whose parent is `pid`."""
    found = set()
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            with contextlib.suppress(OSError, IndexError, ValueError):
                if int((proc / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    found.add(int(proc.name))
    return found


class ServerLog:
    """The server's log lines as they come: counted, errors and warnings kept by message."""

    def __init__(self, echo: Callable[[str], None] | None = None) -> None:
        self.echo = echo  # shown errors as they come
        self.lines = 0
        self.errors: list[tuple[float, str]] = []  # (wall time of the line, line)
        self.warnings: Counter[str] = Counter()
        self._t = time.time()  # of the last line that had a time (a traceback's lines have none)

    def add(self, line: str) -> None:
        """One line of the server's stderr."""
        self.lines += 1
        with contextlib.suppress(ValueError):
            self._t = datetime.strptime(line[:23], "%Y-%m-%d %H:%M:%S,%f").timestamp()
        if " ERROR " in line or " CRITICAL " in line or line.startswith("Traceback"):
            self.errors.append((self._t, line))
            if self.echo is not None:
                self.echo(f"server: {line}")
        elif " WARNING " in line:
            # Counted by what it says, without the time and the numbers in it.
            self.warnings[re.sub(r"\d+", "N", line.split(" WARNING ", 1)[1])[:120]] += 1

    def split(self, windows: list[tuple[float, float]]) -> tuple[list[str], list[str]]:
        """The error lines outside the (wall time) windows, and those inside one."""
        outside, inside = [], []
        for t, line in self.errors:
            (inside if any(a <= t <= b for a, b in windows) else outside).append(line)
        return outside, inside


async def game_rows(dsn: str) -> dict[str, int]:
    """How many rows the games table holds per game id."""
    conn = await asyncpg.connect(dsn, timeout=5)
    try:
        rows = await conn.fetch("SELECT id::text AS id, count(*) AS n FROM games GROUP BY id")
    finally:
        await conn.close()
    return {r["id"]: int(r["n"]) for r in rows}


class Minutes:
    """Samples the server every second; one table row a minute; the run's memory and CPU."""

    def __init__(
        self,
        run: SoakRun,
        kiosk: Watcher,
        slow: SlowReader,
        log: ServerLog,
        pid: int,
        warmup_s: float,
    ) -> None:
        self.run, self.kiosk, self.slow, self.log = run, kiosk, slow, log
        self.pid = pid
        self.warmup_s = warmup_s
        self.samples: list[tuple[float, float, float, float]] = []  # (t, rss MB, cpu s, load)
        self.rows: list[dict[str, Any]] = []
        self.children: set[int] = set()

    def _counts(self) -> dict[str, float]:
        """Every counter a row reports a rate of, now."""
        run = self.run
        return {
            "snap/s": run.players.counts()["snapshots"],
            "frames/s": run.players.counts()["frames"],
            "op/s": sum(run.operator.counts.values()),
            "state/s": run.state.counts["diff"],
            "slow_kb/s": self.slow.bytes / 1024,
        }

    async def sample(self, total_s: float, log: Callable[[str], None]) -> None:
        """Sample until `total_s` after the run's start, printing a row each minute."""
        t0 = self.run.t0
        log("  ".join(name.rjust(width) for name, width in COLUMNS))
        minute, start_counts = 1, self._counts()
        while (now := time.monotonic()) < t0 + total_s:
            figures = proc_rss_cpu(self.pid)
            if figures is None:
                raise RuntimeError("the server process is gone")
            self.samples.append((now - t0, *figures, os.getloadavg()[0]))
            if len(self.samples) % 10 == 1:
                self.children |= children_of(self.pid)
            if now >= t0 + 60 * minute or now + 1.0 >= t0 + total_s:
                counts = self._counts()
                self.rows.append(await self._row(minute, now - t0, start_counts, counts))
                log("  ".join(str(self.rows[-1][n]).rjust(w) for n, w in COLUMNS))
                minute, start_counts = minute + 1, counts
            await asyncio.sleep(max(0.0, t0 + len(self.samples) - time.monotonic()))

    async def _row(
        self, minute: int, t: float, before: dict[str, float], after: dict[str, float]
    ) -> dict[str, Any]:
        """The table's row for the minute ending at `t` (seconds into the run)."""
        t0, start = self.run.t0, 60.0 * (minute - 1)
        inside = [s for s in self.samples if start <= s[0] <= t]
        events = [e for at, e in self.run.operator.events if start <= at - t0 <= t]
        seconds = max(1.0, t - start)
        try:
            rows: Any = sum((await game_rows(self.run.cluster.dsn())).values())
        except (OSError, asyncpg.PostgresError, TimeoutError):
            rows = "-"  # the database is down
        return {
            "min": minute,
            "started": sum(e["type"] == "game_started" for e in events),
            "ended": sum(e["type"] == "game_over" for e in events),
            "rows": rows,
            "rss_mb": round(inside[-1][1], 1),
            "cpu_%": round(
                100 * (inside[-1][2] - inside[0][2]) / max(1.0, inside[-1][0] - inside[0][0]), 1
            ),
            "load": round(inside[-1][3], 2),
            **{k: round((after[k] - before[k]) / seconds, 1) for k in after},
            "kiosk": self.kiosk.counts["scores"],
            "errors": len(self.log.errors),  # all, faults too
        }

    def result(self, fault_windows: list[tuple[float, float]]) -> dict[str, Any]:
        """Memory after warm-up, CPU, load and log figures (errors outside the faults'
        wall-time windows, and those inside), and the table."""
        outside, inside = self.log.split(fault_windows)
        end = self.samples[-1][0]
        warm = [s[1] for s in self.samples if self.warmup_s <= s[0] < self.warmup_s + 60]
        last = [s[1] for s in self.samples if s[0] >= end - 60]
        after = [s[1] for s in self.samples if s[0] >= self.warmup_s]
        rss_warm = statistics.median(warm) if warm else None
        rss_end = statistics.median(last)
        cpu = (self.samples[-1][2] - self.samples[0][2]) / max(1.0, end - self.samples[0][0])
        loads = [s[3] for s in self.samples]
        return {
            "seconds": round(end, 1),
            "warmup_s": self.warmup_s,
            "rss_mb": {
                "warm": round(rss_warm, 1) if rss_warm else None,
                "end": round(rss_end, 1),
                "max": round(max(after, default=rss_end), 1),
            },
            "rss_growth_pct": round(100 * (rss_end - rss_warm) / rss_warm, 2) if rss_warm else None,
            "server_cpu_pct": round(100 * cpu, 1),
            "load_avg_1m": {"mean": round(statistics.fmean(loads), 2), "max": round(max(loads), 2)},
            "log_lines": self.log.lines,
            "log_errors": len(outside),
            "log_error_lines": outside[:5],
            "log_errors_during_faults": inside[:5],
            "log_warnings": dict(self.log.warnings.most_common(8)),
            "minutes": self.rows,
        }
