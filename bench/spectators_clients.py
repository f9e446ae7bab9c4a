"""Spectators for bench.spectators: `--count` Socket.IO clients on `/state`, in one process.

Each is aiohttp's websocket client speaking engine.io itself (a browser's socket.io-client decodes
every packet and runs its handlers; a measuring harness needs neither, and hundreds must fit in a
process without being what fills the cores): connect to `/state`, answer engine.io's pings, and
for every `diff` take the oldest pose time `t` in it (the arena's monotonic clock at the emit)
from the text with a regular expression, not a JSON parse. On uvloop, as `arena serve` runs.
Commands on stdin, one a line: `measure` (from now on count latencies), `report` (print one JSON
line: the latency histogram since `measure`, messages, clients still connected), then stdin
closes and it exits.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import re
import sys
import time

import aiohttp

BIN_MS = 0.1
BINS = 20_000  # up to 2 s; later ones go to the last bin
STAMP = re.compile(r'"t":(-?[0-9.]+(?:[eE][-+]?[0-9]+)?)')
CONNECT_AT_ONCE = 25
CONNECT_S = 45.0
DIFF = '42/state,["diff"'


class Spectators:
    def __init__(self, count: int) -> None:
        self.count = count
        self.measuring = False
        self.histogram = [0] * BINS
        self.messages = 0
        self.connected = 0
        self.failed = 0
        self.lost = 0
        self.opened = 0  # connected once, or failed
        self.all_opened = asyncio.Event()

    def measure(self) -> None:
        self.histogram = [0] * BINS
        self.messages = 0
        self.measuring = True

    def _opened(self) -> None:
        self.opened += 1
        if self.opened == self.count:
            self.all_opened.set()

    async def one(self, http: aiohttp.ClientSession, url: str, gate: asyncio.Semaphore) -> None:
        async with gate:
            try:
                ws = await http.ws_connect(url, timeout=aiohttp.ClientWSTimeout(ws_receive=None))
                if not (await ws.receive_str(timeout=CONNECT_S)).startswith("0{"):
                    raise ValueError("no engine.io open packet")
                await ws.send_str("40/state,")
                while not (await ws.receive_str(timeout=CONNECT_S)).startswith("40/state,"):
                    pass
            except (OSError, ValueError, TypeError, TimeoutError, aiohttp.ClientError):
                self.failed += 1
                self._opened()
                return
        self.connected += 1
        self._opened()
        try:
            async for message in ws:
                text = message.data
                if text == "2":
                    await ws.send_str("3")
                    continue
                if not self.measuring or type(text) is not str or not text.startswith(DIFF):
                    continue
                stamps = STAMP.findall(text)
                if not stamps:
                    continue
                latency_ms = (time.monotonic() - min(map(float, stamps))) * 1e3
                self.histogram[min(BINS - 1, max(0, int(latency_ms / BIN_MS)))] += 1
                self.messages += 1
            self.lost += 1  # the server ended it
        except (OSError, aiohttp.ClientError):
            self.lost += 1
        finally:
            self.connected -= 1
            await ws.close()


async def main(args: argparse.Namespace) -> None:
    urls = [
        f"http://127.0.0.1:{p}/socket.io/?EIO=4&transport=websocket" for p in args.ports.split(",")
    ]
    spectators = Spectators(args.count)
    gate = asyncio.Semaphore(CONNECT_AT_ONCE)
    connector = aiohttp.TCPConnector(limit=0, local_addr=(args.address, 0))
    http = aiohttp.ClientSession(connector=connector)
    tasks = [
        asyncio.create_task(spectators.one(http, urls[i % len(urls)], gate))
        for i in range(args.count)
    ]
    # On a starved machine not all connect in time: go on with those that did (the bench says).
    with contextlib.suppress(TimeoutError):
        await asyncio.wait_for(spectators.all_opened.wait(), CONNECT_S)
    hello = {
        "connected": spectators.connected,
        "failed": spectators.failed,
        "lost": spectators.lost,
    }
    print(json.dumps(hello), flush=True)
    loop = asyncio.get_running_loop()
    while line := await loop.run_in_executor(None, sys.stdin.readline):
        command = line.strip()
        if command == "measure":
            spectators.measure()
        elif command == "report":
            print(json.dumps({
                "histogram": spectators.histogram, "bin_ms": BIN_MS,
                "messages": spectators.messages, "connected": spectators.connected,
                "failed": spectators.failed, "lost": spectators.lost,
            }), flush=True)  # fmt: skip
    for task in tasks:
        task.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)
    await http.close()


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--ports", required=True, help="the spectate processes' ports, a,b")
    parser.add_argument("--count", type=int, required=True)
    parser.add_argument("--address", default="127.0.0.1", help="the clients' source address")
    try:
        import uvloop
    except ImportError:
        uvloop = None
    with asyncio.Runner(loop_factory=uvloop.new_event_loop if uvloop else None) as runner:
        runner.run(main(parser.parse_args()))
