"""Spectators for bench.spectators: `--count` Socket.IO clients on `/state`, in one process.

Each is a websocket by hand (tests/raw_ws.py: a few microseconds a message, so hundreds fit in a
process): connect to `/state`, answer engine.io's pings, and for every `diff` take the newest pose
time `t` (the arena's monotonic clock at the emit) from the text with a regular expression, not a
JSON parse. Commands on stdin, one a line: `measure` (from now on count latencies), `report`
(print one JSON line: the latency histogram since `measure`, messages, clients still connected),
then stdin closes and it exits.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import re
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from tests.raw_ws import frame, raw_socketio, read_frame  # noqa: E402

BIN_MS = 0.1
BINS = 20_000  # up to 2 s; later ones go to the last bin
STAMP = re.compile(r'"t":(-?[0-9.]+(?:[eE][-+]?[0-9]+)?)')
CONNECT_AT_ONCE = 25
CONNECT_S = 45.0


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

    async def one(self, port: int, address: str, gate: asyncio.Semaphore) -> None:
        async with gate:
            try:
                reader, writer = await raw_socketio(port, address)
                writer.write(frame("40/state,"))
                while not (await read_frame(reader)).startswith("40/state,"):
                    pass
            except (OSError, AssertionError, asyncio.IncompleteReadError):
                self.failed += 1
                self._opened()
                return
        self.connected += 1
        self._opened()
        try:
            while True:
                text = await read_frame(reader)
                if text == "2":
                    writer.write(frame("3"))
                    continue
                if not self.measuring or not text.startswith('42/state,["diff"'):
                    continue
                stamp = STAMP.search(text)
                if stamp is None:
                    continue
                latency_ms = (time.monotonic() - float(stamp.group(1))) * 1e3
                self.histogram[min(BINS - 1, max(0, int(latency_ms / BIN_MS)))] += 1
                self.messages += 1
        except (OSError, asyncio.IncompleteReadError):
            self.lost += 1
        finally:
            self.connected -= 1
            writer.close()


async def main(args: argparse.Namespace) -> None:
    ports = [int(p) for p in args.ports.split(",")]
    spectators = Spectators(args.count)
    gate = asyncio.Semaphore(CONNECT_AT_ONCE)
    tasks = [
        asyncio.create_task(spectators.one(ports[i % len(ports)], args.address, gate))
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


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--ports", required=True, help="the spectate processes' ports, a,b")
    parser.add_argument("--count", type=int, required=True)
    parser.add_argument("--address", default="127.0.0.1", help="the clients' source address")
    asyncio.run(main(parser.parse_args()))
