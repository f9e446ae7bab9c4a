"""Soak: `arena demo --headless` for 10 minutes under browsers and faults; JSON on the last line.

The server process (bench/soak_server.py: 6 simulated robots, 4 of them played by the built-in
bots, the live cameras, the real server) runs on a PostgreSQL cluster of this process. Six
browser-like Socket.IO clients come from here: two players on `/game` (the bot policy, acking
their robot's video like the player page, registering a nickname after each game), the operator
console's `/operator` and `/state`, the kiosk's `/kiosk`, and one `/state` client on a slow link
(a 4 KB receive buffer read at 4 KB/s). Games start and end by themselves. Once each, mid-game:
a robot's link cut for 5 s, the overhead stream cut for 3 s, PostgreSQL stopped for 20 s across a
game's end, a player's page reloaded (bench/soak_faults.py). Every minute one row of the table;
at the end: every finished game's row in PostgreSQL exactly once, the server's RSS growth after
warm-up, the errors in its log, what each fault did.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import platform
import resource
import shutil
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import aiohttp  # noqa: E402
from socketio.exceptions import SocketIOError  # noqa: E402

from arena.sim.ports import free_port_block  # noqa: E402
from arena.store.cluster import EmbeddedPostgres  # noqa: E402
from bench.soak_clients import Players, SlowReader, Watcher  # noqa: E402
from bench.soak_faults import FAULTS, SoakRun  # noqa: E402
from bench.soak_report import Minutes, ServerLog, alive, game_rows  # noqa: E402
from tests.pg import make_temp_root  # noqa: E402

STOP_S = 30.0
AFTER_FAULT_S = 5.0  # what the log says this soon after a fault is still the fault's
FAULT_AT = {"robot_link": 0.2, "overhead": 0.35, "database": 0.5, "reload": 0.75}  # of the run


class ServerProcess:
    """bench/soak_server.py as a child: its ready line, its answers, its log."""

    def __init__(
        self, proc: asyncio.subprocess.Process, echo: Callable[[str], None], keep: Path | None
    ) -> None:
        self.proc = proc
        self.log = ServerLog(echo)
        self._keep = None if keep is None else keep.open("w")
        self.answers: asyncio.Queue[dict[str, Any]] = asyncio.Queue()
        self._tasks = [asyncio.create_task(self._read_log()), asyncio.create_task(self._read())]

    @classmethod
    async def start(
        cls, args: argparse.Namespace, port: int, root: Path, dsn: str, echo: Callable[[str], None]
    ) -> Any:
        """Start it; return it with its ready line once it serves."""
        proc = await asyncio.create_subprocess_exec(
            sys.executable, str(REPO / "bench" / "soak_server.py"),
            "--robots", str(args.robots), "--bots", str(args.bots), "--port", str(port),
            "--data-dir", str(root / "data"), "--database-url", dsn,
            stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE,
        )  # fmt: skip
        server = cls(proc, echo, args.log)
        try:
            async with asyncio.timeout(180):
                ready = await server.answers.get()
        except BaseException:
            await server.stop()
            raise
        return server, ready

    async def _read(self) -> None:
        assert self.proc.stdout is not None
        while line := await self.proc.stdout.readline():
            with contextlib.suppress(ValueError):
                await self.answers.put(json.loads(line))

    async def _read_log(self) -> None:
        assert self.proc.stderr is not None
        while line := await self.proc.stderr.readline():
            text = line.decode(errors="replace").rstrip()
            self.log.add(text)
            if self._keep is not None:
                print(text, file=self._keep, flush=True)

    async def command(self, line: dict[str, Any]) -> dict[str, Any]:
        """Send one fault line and wait for its answer."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(json.dumps(line).encode() + b"\n")
        await self.proc.stdin.drain()
        async with asyncio.timeout(180):
            return await self.answers.get()

    async def stop(self) -> tuple[int, dict[str, list[str]]]:
        """Close its stdin (it stops every part; SIGTERM, then SIGKILL, if it does not within
        STOP_S); its exit code and the games it started and ended."""
        assert self.proc.stdin is not None
        if not self.proc.stdin.is_closing():
            self.proc.stdin.close()
        code = -1
        for escalate in (None, self.proc.terminate, self.proc.kill):
            if escalate is not None:
                escalate()
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(STOP_S):
                    code = await self.proc.wait()
                    break
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        if self._keep is not None:
            self._keep.close()
        games: dict[str, list[str]] = {}
        while not self.answers.empty():
            games = self.answers.get_nowait().get("games", games)
        return code, games


def _own_cpu_s() -> float:
    """CPU seconds this process (the clients) has used."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


async def login(http: aiohttp.ClientSession, base_url: str, password: str) -> str:
    """The operator's session cookie, signed in like the console's login form."""
    body = {"password": password}
    async with http.post(f"{base_url}/api/operator/login", json=body) as response:
        response.raise_for_status()
        return "; ".join(f"{k}={m.value}" for k, m in response.cookies.items())


async def run_faults(
    run: SoakRun,
    total_s: float,
    results: dict[str, Any],
    windows: list[tuple[float, float]],
    log: Callable[[str], None],
) -> None:
    """Each fault once, at its share of the run (later when its game is not there yet); the
    wall time each one took, with AFTER_FAULT_S more, goes into `windows`."""
    for name, share in FAULT_AT.items():
        await asyncio.sleep(max(0.0, run.t0 + share * total_s - time.monotonic()))
        at, wall = round(time.monotonic() - run.t0, 1), time.time()
        log(f"fault {name} at {at} s")
        try:
            results[name] = {"at_s": at} | await FAULTS[name](run)
        except (TimeoutError, RuntimeError, OSError, aiohttp.ClientError, SocketIOError) as err:
            results[name] = {"at_s": at, "error": f"{type(err).__name__}: {err}"}
        windows.append((wall, time.time() + AFTER_FAULT_S))
        log(f"fault {name}: {json.dumps(results[name])}")


async def soak(args: argparse.Namespace, root: Path) -> dict[str, Any]:
    """Run it all for `args.minutes` on a cluster of our own; the result."""
    cluster = EmbeddedPostgres(root / "postgres")
    await cluster.start()
    try:
        return await _with_cluster(args, root, cluster)
    finally:
        if cluster.running:
            await cluster.stop()


async def _with_cluster(
    args: argparse.Namespace, root: Path, cluster: EmbeddedPostgres
) -> dict[str, Any]:
    """The server process on `cluster`, measured, stopped; then its rows checked."""
    port = free_port_block(1)
    t0 = [time.monotonic()]

    def log(text: str) -> None:
        print(f"[{time.monotonic() - t0[0]:6.1f} s] {text}", flush=True)

    server, ready = await ServerProcess.start(args, port, root, cluster.dsn(), log)
    log(f"server ready: {ready['base_url']}")
    try:
        measured = await _measure(args, ready, port, cluster, server, t0, log)
    finally:
        code, games = await server.stop()
    minutes, watchers, players, slow, faults, windows = measured
    operator = watchers[0]
    left = alive(minutes.children | {ready["pid"]})
    # The games the server started and ended (it says at its end); the console saw these:
    seen = {e["game_id"]: e for _, e in operator.events if e["type"] == "game_over"}
    over, started = set(games.get("game_over", ())), set(games.get("game_started", ()))
    rows = await game_rows(cluster.dsn())
    durations = [e["duration_s"] for e in seen.values()]
    return minutes.result(windows) | {
        "games_started": len(started),
        "games_ended": len(over),
        "games_ended_seen_by_console": len(seen),
        "game_rows": sum(rows.values()),
        "rows_exactly_once": bool(over) and rows == dict.fromkeys(over, 1),
        "rows_missing": sorted(g for g in over if g not in rows),
        "rows_duplicated": sorted(g for g, n in rows.items() if n > 1),
        "rows_unknown": sorted(g for g in rows if g not in over),
        "game_s": {
            "p50": round(statistics.median(durations), 1) if durations else None,
            "max": max(durations, default=None),
        },
        "browser_players": {
            "games_over": players.games_over,
            "registered": players.registered,
            "refused_starts": players.refused,
            **players.counts(),
        },
        "watcher_disconnects": {
            w.namespace: [f"{at - t0[0]:.0f} s: {why}" for at, why in w.disconnects]
            for w in watchers
        },
        "slow_reader": {
            "connects": slow.connects,
            "dropped": slow.dropped,
            "kb": round(slow.bytes / 1024, 1),
            "messages": slow.messages,
        },
        "faults": faults,
        "server_exit_code": code,
        "left_running": left,
        "bench_cpu_pct": round(100 * _own_cpu_s() / (time.monotonic() - t0[0]), 1),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
    }


async def _measure(
    args: argparse.Namespace,
    ready: dict[str, Any],
    port: int,
    cluster: EmbeddedPostgres,
    server: ServerProcess,
    t0: list[float],
    log: Callable[[str], None],
) -> tuple[
    Minutes, tuple[Watcher, ...], Players, SlowReader, dict[str, Any], list[tuple[float, float]]
]:
    """The clients, the sampler and the faults for the run's length."""
    base_url, total_s = ready["base_url"], args.minutes * 60.0
    faults: dict[str, Any] = {}
    windows: list[tuple[float, float]] = []
    async with aiohttp.ClientSession() as http:
        cookie = await login(http, base_url, ready["password"])
        operator = Watcher(base_url, "/operator", cookie)
        state = Watcher(base_url, "/state", cookie)
        kiosk = Watcher(base_url, "/kiosk")
        players, slow = Players(base_url, 2), SlowReader(port)
        try:
            for watcher in (operator, state, kiosk):
                await watcher.connect()
            t0[0] = time.monotonic()
            run = SoakRun(base_url, http, cluster, operator, state, players, server.command, t0[0])
            minutes = Minutes(run, kiosk, slow, server.log, ready["pid"], args.warmup)
            sampling = asyncio.create_task(minutes.sample(total_s, log))
            tasks = [asyncio.create_task(players.run()), asyncio.create_task(slow.run())]
            if not args.no_faults:
                tasks.append(asyncio.create_task(run_faults(run, total_s, faults, windows, log)))
            try:
                await sampling
                if not args.no_faults:  # a fault still waiting for its game: two more minutes
                    with contextlib.suppress(TimeoutError):
                        async with asyncio.timeout(120):
                            await tasks[-1]
            finally:
                for task in [sampling, *tasks]:
                    task.cancel()
                await asyncio.gather(sampling, *tasks, return_exceptions=True)
        finally:
            for watcher in (operator, state, kiosk):
                await watcher.close()
    return minutes, (operator, state, kiosk), players, slow, faults, windows


def main() -> None:
    """Parse arguments, run, print the table as it goes and the JSON line at the end."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--warmup", type=float, default=60.0, help="seconds before RSS counts")
    parser.add_argument("--robots", type=int, default=6)
    parser.add_argument("--bots", type=int, default=4)
    parser.add_argument("--no-faults", action="store_true")
    parser.add_argument("--log", type=Path, help="keep the server's log in this file")
    args = parser.parse_args()
    root = make_temp_root("arena-bench-soak-")  # reachable by PostgreSQL's own user
    try:
        result = asyncio.run(soak(args, root))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
