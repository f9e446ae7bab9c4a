"""1000 spectators over two `arena spectate` processes and a real Redis: how late poses reach
them, and what they cost the arena.

Processes, all on loopback: Debian's `redis-server`; the arena (bench/spectators_arena.py: the
arena's own hub and Redis manager, 10 robots' poses at 30 Hz, each stamped with the monotonic
clock as it is emitted); two `arena spectate` processes; `--client-processes` processes of
spectators (bench/spectators_clients.py), `--spectators` in all, spread over both spectate
processes.

Windows of `BENCH_SECONDS` (25) each: the arena's own CPU time (utime + stime from /proc) with no
spectator, then with all of them connected (and every diff's latency, the client's receipt minus
the arena's stamp, so it includes Redis, the spectate process and the client's own turn), then
again with none after they left. `arena_cpu_ratio` is the middle window's CPU over the mean of the
other two. Prints one JSON object on its last line.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import shutil
import socket
import sys
import tempfile
import time
import urllib.request
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from tests.redis_kit import RedisServer  # noqa: E402

WINDOW_S = float(os.environ.get("BENCH_SECONDS", "25"))
SETTLE_S = 3.0
TICKS = os.sysconf("SC_CLK_TCK")


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def cpu_s(pid: int) -> float:
    """A process's CPU time so far, all its threads (utime + stime)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


async def _line(proc: asyncio.subprocess.Process, timeout_s: float) -> str:
    assert proc.stdout is not None
    async with asyncio.timeout(timeout_s):
        line = await proc.stdout.readline()
    if not line:
        raise RuntimeError(f"process {proc.pid} ended early (exit {await proc.wait()})")
    return line.decode().strip()


async def _spawn(*args: str) -> asyncio.subprocess.Process:
    return await asyncio.create_subprocess_exec(
        sys.executable, *args, cwd=REPO, stdin=asyncio.subprocess.PIPE,
        stdout=asyncio.subprocess.PIPE, limit=2**24,
    )  # fmt: skip


async def _stop(*procs: asyncio.subprocess.Process) -> None:
    for proc in procs:
        if proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                proc.terminate()
    for proc in procs:
        try:
            async with asyncio.timeout(10):
                await proc.wait()
        except TimeoutError:
            proc.kill()
            await proc.wait()


def _health(port: int) -> dict[str, Any] | None:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=1) as answer:
            health = json.loads(answer.read())
            return health if answer.status == 200 and isinstance(health, dict) else None
    except (OSError, ValueError):
        return None


def _healthy(port: int) -> bool:
    return _health(port) is not None


async def _window(pids: dict[str, int]) -> dict[str, float]:
    """Each process's CPU as a fraction of a core over one window."""
    start = {name: cpu_s(pid) for name, pid in pids.items()}
    t0 = time.monotonic()
    await asyncio.sleep(WINDOW_S)
    seconds = time.monotonic() - t0
    return {name: round((cpu_s(pid) - start[name]) / seconds, 4) for name, pid in pids.items()}


def _percentile(histogram: list[int], bin_ms: float, q: float) -> float:
    total = sum(histogram)
    target = q * total
    seen = 0
    for i, count in enumerate(histogram):
        seen += count
        if seen >= target:
            return round((i + 1) * bin_ms, 1)
    return round(len(histogram) * bin_ms, 1)


def _written_fraction(
    before: list[dict[str, Any] | None], after: list[dict[str, Any] | None]
) -> float | None:
    """Of the frames the spectate processes sent in the window, the fraction written at once
    to an idle websocket (the rest went through engine.io's queue per socket)."""
    if None in before or None in after:
        return None
    sums = {
        key: sum(a[key] - b[key] for a, b in zip(after, before, strict=True))  # type: ignore[index]
        for key in ("frames_written", "frames_queued")
    }
    total = sums["frames_written"] + sums["frames_queued"]
    return round(sums["frames_written"] / total, 4) if total else None


@contextlib.asynccontextmanager
async def _redis(folder: Path) -> AsyncIterator[RedisServer]:
    binary = shutil.which("redis-server")
    if binary is None:
        raise SystemExit("redis-server is not installed (make test installs Debian's)")
    server = RedisServer(binary, folder)
    await asyncio.to_thread(server.start)
    try:
        yield server
    finally:
        server.stop()


async def main(args: argparse.Namespace) -> dict[str, Any]:
    folder = Path(tempfile.mkdtemp(prefix="arena-bench-spectators-"))
    procs: list[asyncio.subprocess.Process] = []
    async with _redis(folder) as redis:
        try:
            arena = await _spawn(
                str(REPO / "bench" / "spectators_arena.py"), "--redis-url", redis.url,
                "--port", str(_free_port()), "--robots", str(args.robots), "--hz", str(args.hz),
            )  # fmt: skip
            procs.append(arena)
            assert await _line(arena, 60) == "ready"
            ports = [_free_port(), _free_port()]
            (folder / "arena.toml").write_text(
                f'[server]\nhost = "127.0.0.1"\n\n[hub]\nredis_url = "{redis.url}"\n'
            )
            for port in ports:
                procs.append(await _spawn(
                    "-m", "arena", "spectate", "--config", str(folder / "arena.toml"),
                    "--port", str(port),
                ))  # fmt: skip
            deadline = time.monotonic() + 60
            while not all(await asyncio.to_thread(lambda: [_healthy(p) for p in ports])):
                if time.monotonic() > deadline:
                    raise RuntimeError("arena spectate did not answer /health within 60 s")
                await asyncio.sleep(0.2)
            spectate = {f"spectate_{i}": p.pid for i, p in enumerate(procs[1:3])}
            await asyncio.sleep(SETTLE_S)
            none_before = await _window({"arena": arena.pid, **spectate})

            started = time.monotonic()
            per = [args.spectators // args.client_processes] * args.client_processes
            per[0] += args.spectators - sum(per)
            clients = []
            for n in per:
                clients.append(await _spawn(
                    str(REPO / "bench" / "spectators_clients.py"),
                    "--ports", ",".join(map(str, ports)), "--count", str(n),
                ))  # fmt: skip
            procs += clients
            hello = [json.loads(await _line(c, 120)) for c in clients]
            connect_s = time.monotonic() - started
            await asyncio.sleep(SETTLE_S)
            for c in clients:
                assert c.stdin is not None
                c.stdin.write(b"measure\n")
                await c.stdin.drain()
            client_pids = {f"clients_{i}": c.pid for i, c in enumerate(clients)}
            before = [await asyncio.to_thread(_health, p) for p in ports]
            with_spectators = await _window({"arena": arena.pid, **spectate, **client_pids})
            after = [await asyncio.to_thread(_health, p) for p in ports]
            reports = []
            for c in clients:
                assert c.stdin is not None
                c.stdin.write(b"report\n")
                await c.stdin.drain()
                reports.append(json.loads(await _line(c, 60)))
            for c in clients:
                assert c.stdin is not None
                c.stdin.close()
            await _stop(*clients)
            await asyncio.sleep(SETTLE_S)
            none_after = await _window({"arena": arena.pid, **spectate})
        finally:
            await _stop(*procs)  # before Redis goes
    shutil.rmtree(folder, ignore_errors=True)

    histogram = [sum(bins) for bins in zip(*(r["histogram"] for r in reports), strict=True)]
    bin_ms = reports[0]["bin_ms"]
    messages = sum(r["messages"] for r in reports)
    arena_none = (none_before["arena"] + none_after["arena"]) / 2
    return {
        "spectators": args.spectators,
        "connected": sum(h["connected"] for h in hello),
        "connect_failed": sum(h["failed"] for h in hello),
        "still_connected": sum(r["connected"] for r in reports),
        "lost": sum(r["lost"] for r in reports),
        "connect_s": round(connect_s, 1),
        "robots": args.robots,
        "pose_hz": args.hz,
        "window_s": WINDOW_S,
        "diffs_per_spectator_per_s": round(messages / max(1, args.spectators) / WINDOW_S, 1),
        "latency_ms": {
            "p50": _percentile(histogram, bin_ms, 0.5),
            "p99": _percentile(histogram, bin_ms, 0.99),
            "max": _percentile(histogram, bin_ms, 1.0),
            "samples": messages,
        },
        "arena_core_fraction": {
            "none_before": none_before["arena"],
            "spectators": with_spectators["arena"],
            "none_after": none_after["arena"],
        },
        "arena_cpu_ratio": round(with_spectators["arena"] / arena_none, 3) if arena_none else None,
        "spectate_core_fraction": [with_spectators[name] for name in spectate],
        "spectate_frames_written_at_once": _written_fraction(before, after),
        "clients_core_fraction": round(sum(with_spectators[n] for n in client_pids), 3),
        "load_average": os.getloadavg()[0],
        "cpus": os.cpu_count(),
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--spectators", type=int, default=1000)
    parser.add_argument("--client-processes", type=int, default=4)
    parser.add_argument("--robots", type=int, default=10)
    parser.add_argument("--hz", type=float, default=30.0)
    print(json.dumps(asyncio.run(main(parser.parse_args()))))
