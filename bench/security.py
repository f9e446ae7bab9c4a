"""Security benchmark: the Socket.IO and login attacks of the second outside probe against a real
`arena serve` on loopback; prints one JSON object on its last line.

Each attack gets a freshly started server (bench.hostile.Server: embedded PostgreSQL, a synthetic
IP Webcam camera), so no attack's limits carry over into the next:
- `attachment_flood`: from 127.0.0.2, a `/control` binary event declaring 10^9 attachments, then
  60 kB binary frames at 150 a second (under the 200 packets a second limit), pings answered:
  the server's RSS before, its peak while the flood runs and after, and whether it cut the flood;
- `login_burst`: 64 keep-alive connections from 127.0.0.2 send a login's headers, then all 64
  bodies at once (63 wrong passwords, the right one last): how many were evaluated (401 or 200)
  and whether the right one signed in;
- `twenty_addresses`: the same burst from 20 addresses at once (1280 guesses): how many were
  evaluated, and in how long;
- `silent_client`: a websocket that answers two pings and falls silent (reading on): seconds from
  its last answer to the server cutting it, three times.

    .venv/bin/python -m bench.security [--flood-s 5] [--repo PATH]

`--repo` runs the server from another checkout (a `git worktree` of an older commit) with this
checkout's benchmark, to compare the code before and after.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import resource
import sys
import time
from collections import Counter
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import bench.hostile as hostile  # noqa: E402
from bench.hostile_attacks import PASSWORD  # noqa: E402
from tests.raw_ws import binary_frame, frame, raw_socketio, read_frame  # noqa: E402

ATTACKER = "127.0.0.2"


async def attachment_flood(server: hostile.Server, flood_s: float) -> dict[str, Any]:
    """10^9 declared attachments, then 60 kB frames at 150 a second; RSS before, peak, after,
    and over as long a stretch before it without the attack (a server that just started still
    grows a little by itself)."""
    await asyncio.sleep(5.0)
    rss_idle = server.rss_kb()
    await asyncio.sleep(flood_s + 2.0)
    rss_before = server.rss_kb()
    reader, writer = await raw_socketio(server.http_port, ATTACKER)
    writer.write(frame("40/control,"))
    await read_frame(reader)
    writer.write(frame('451000000000-/control,["drive",{"_placeholder":true,"num":0}]'))
    attachment = binary_frame(bytes(60_000)) + frame("3")  # a pong along: pings answered
    sent, peak, cut_after = 0, rss_before, None
    started = time.monotonic()
    while time.monotonic() - started < flood_s:
        try:
            writer.write(attachment)
            await writer.drain()
        except ConnectionError:
            cut_after = sent
            break
        sent += 1
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(reader.read(65536), 1 / 150)
        if reader.at_eof():
            cut_after = sent
            break
        if sent % 15 == 0:
            peak = max(peak, server.rss_kb())
    writer.close()
    await asyncio.sleep(2.0)
    return {
        "frames_sent": sent,
        "cut_after_frames": cut_after,
        "megabytes_sent": round(sent * 60_000 / 1e6, 1),
        "rss_before_kb": rss_before,
        "rss_peak_kb": max(peak, server.rss_kb()),
        "rss_after_kb": server.rss_kb(),
        "rss_growth_kb": max(peak, server.rss_kb()) - rss_before,
        "rss_growth_without_attack_kb": rss_before - rss_idle,
    }


class _KeptAlive:
    """A keep-alive HTTP/1.1 connection that has had one request answered."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader, self.writer = reader, writer

    @classmethod
    async def open(cls, port: int, address: str) -> _KeptAlive:
        reader, writer = await asyncio.open_connection("127.0.0.1", port, local_addr=(address, 0))
        conn = cls(reader, writer)
        writer.write(b"GET /api/operator/session HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        await conn.status()
        return conn

    async def status(self) -> int:
        head = await self.reader.readuntil(b"\r\n\r\n")
        length = next(
            int(line.split(b":", 1)[1])
            for line in head.split(b"\r\n")
            if line.lower().startswith(b"content-length:")
        )
        await self.reader.readexactly(length)
        return int(head.split(b" ", 2)[1])


# Connections being opened at once: the server keeps at most 1024 that have sent nothing yet.
_OPENING = asyncio.Semaphore(256)


async def _kept_alive(port: int, address: str) -> _KeptAlive:
    """A keep-alive connection from `address`, opened with at most 256 others at once."""
    async with _OPENING:
        return await _KeptAlive.open(port, address)


async def _burst(port: int, address: str, right_last: bool) -> Counter[str]:
    """64 keep-alive connections: login headers, then every body at once; statuses counted."""
    conns = await asyncio.gather(*(_kept_alive(port, address) for _ in range(64)))
    bodies = [json.dumps({"password": f"wrong-{address}-{i}"}).encode() for i in range(64)]
    if right_last:
        bodies[-1] = json.dumps({"password": PASSWORD}).encode()
    for conn, body in zip(conns, bodies, strict=True):
        conn.writer.write(
            b"POST /api/operator/login HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            b"Content-Type: application/json\r\nContent-Length: %d\r\n\r\n" % len(body)
        )
    await asyncio.sleep(0.5)  # every header read before any body comes
    for conn, body in zip(conns, bodies, strict=True):
        conn.writer.write(body)
    statuses = await asyncio.gather(
        *(asyncio.wait_for(c.status(), 30) for c in conns), return_exceptions=True
    )
    for conn in conns:
        conn.writer.close()
    seen: Counter[str] = Counter(
        str(s) if isinstance(s, int) else type(s).__name__ for s in statuses
    )
    if right_last:
        seen["right_password_status"] = statuses[-1] if isinstance(statuses[-1], int) else 0
    return seen


async def login_burst(server: hostile.Server) -> dict[str, Any]:
    """The burst of 64 from one address, the right password last."""
    seen = await _burst(server.http_port, ATTACKER, right_last=True)
    right = seen.pop("right_password_status")
    return {
        "guesses": 64,
        "evaluated": seen["401"] + seen["200"],
        "refused_429": seen["429"],
        "right_password_signed_in": right == 200,
        "statuses": dict(seen),
    }


async def twenty_addresses(server: hostile.Server) -> dict[str, Any]:
    """The burst from 20 addresses at once."""
    started = time.monotonic()
    results = await asyncio.gather(
        *(_burst(server.http_port, f"127.0.3.{i}", right_last=False) for i in range(1, 21))
    )
    elapsed = time.monotonic() - started
    total: Counter[str] = Counter()
    for seen in results:
        total.update(seen)
    return {
        "guesses": 64 * 20,
        "evaluated": total["401"] + total["200"],
        "refused_429": total["429"],
        "seconds": round(elapsed, 2),
        "statuses": dict(total),
    }


async def silent_client(server: hostile.Server) -> dict[str, Any]:
    """Seconds from a silent websocket's last ping answer to the server's cut, three times."""
    cuts = []
    for _ in range(3):
        reader, writer = await raw_socketio(server.http_port, ATTACKER)
        writer.write(frame("40/control,"))
        await read_frame(reader)
        for _ in range(2):
            while (await read_frame(reader)) != "2":
                pass
            writer.write(frame("3"))
        last = time.monotonic()
        with contextlib.suppress(ConnectionError, asyncio.IncompleteReadError):
            async with asyncio.timeout(60):
                while await reader.read(65536):
                    pass
        cuts.append(round(time.monotonic() - last, 2))
        writer.close()
    return {"cut_after_s": cuts}


async def with_server(
    repo: Path, attack: Callable[[hostile.Server], Awaitable[dict[str, Any]]]
) -> dict[str, Any]:
    """Start a server from `repo`, run `attack` against it, stop it."""
    # Room for the 64 connections of a burst beside the one that asked first.
    extra = "\n[server]\nmax_connections_per_address = 128\n"
    async with hostile.running_server("arena-security-", repo, extra) as server:
        result = await attack(server)
        await asyncio.to_thread(server.stop)
        return result


async def bench(repo: Path, flood_s: float) -> dict[str, Any]:
    """Every attack on a server of its own."""
    _, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    with contextlib.suppress(ValueError, OSError):
        resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))
    load_before = os.getloadavg()
    result: dict[str, Any] = {
        "repo": str(repo),
        "load_avg_start": [round(v, 2) for v in load_before],
    }
    result["attachment_flood"] = await with_server(repo, lambda s: attachment_flood(s, flood_s))
    result["login_burst"] = await with_server(repo, login_burst)
    result["twenty_addresses"] = await with_server(repo, twenty_addresses)
    result["silent_client"] = await with_server(repo, silent_client)
    result["load_avg_end"] = [round(v, 2) for v in os.getloadavg()]
    return result


def main() -> None:
    """Parse arguments, run, print the JSON on the last line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flood-s", type=float, default=5.0, help="seconds of attachment flood")
    parser.add_argument("--repo", type=Path, default=REPO, help="the checkout the server runs from")
    args = parser.parse_args()
    print(json.dumps(asyncio.run(bench(args.repo.resolve(), args.flood_s))))


if __name__ == "__main__":
    main()
