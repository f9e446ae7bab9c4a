"""Spectators for bench.spectators: `--count` Socket.IO clients on `/state`, in one process.

Each is an asyncio protocol speaking the websocket and engine.io itself (a browser's
socket.io-client decodes every packet and runs its handlers; a measuring harness needs neither,
and hundreds must fit in a process without being what fills the cores): the HTTP upgrade, then
server frames read straight from the bytes received (unmasked, RFC 6455 5.2), engine.io's pings
answered with a masked pong, and for every `diff` the oldest pose time `t` in it (the arena's
monotonic clock at the emit) taken from the bytes with a regular expression, not a JSON parse. It
replaced aiohttp's websocket client, whose frame objects and async iteration made the clients'
processes the biggest user of the cores the bench measures (0.62-0.74 of a core for 1000).
On uvloop, as `arena serve` runs. Commands on stdin, one a line: `measure` (from now on count
latencies), `report` (print one JSON line: the latency histogram since `measure`, messages,
clients still connected), then stdin closes and it exits.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import re
import sys
import time
from typing import cast

BIN_MS = 0.1
BINS = 20_000  # up to 2 s; later ones go to the last bin
STAMP = re.compile(rb'"t":(-?[0-9.]+(?:[eE][-+]?[0-9]+)?)')
CONNECT_AT_ONCE = 25
CONNECT_S = 45.0
DIFF = b'42/state,["diff"'
UPGRADE = (
    "GET /socket.io/?EIO=4&transport=websocket HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
    "Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
    "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n"
)


def masked_text(text: bytes) -> bytes:
    """A short final text frame as a client must send it (masked; `text` under 126 bytes)."""
    mask = os.urandom(4)
    return (
        bytes([0x81, 0x80 | len(text)]) + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(text))
    )


PONG = b"3"
JOIN = b"40/state,"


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

    def opened_one(self, ok: bool) -> None:
        if ok:
            self.connected += 1
        else:
            self.failed += 1
        self.opened += 1
        if self.opened == self.count:
            self.all_opened.set()

    def diff(self, payload: bytes) -> None:
        stamps = STAMP.findall(payload)
        if not stamps:
            return
        latency_ms = (time.monotonic() - min(map(float, stamps))) * 1e3
        self.histogram[min(BINS - 1, max(0, int(latency_ms / BIN_MS)))] += 1
        self.messages += 1


def frame_at(buffer: bytearray, start: int) -> tuple[int, int, int] | None:
    """(opcode, payload start, payload end) of the whole server frame at `start`, or None when
    the buffer does not hold all of it yet."""
    available = len(buffer) - start
    if available < 2:
        return None
    length, head = buffer[start + 1] & 0x7F, 2
    if length >= 126:
        head = 4 if length == 126 else 10
        if available < head:
            return None
        length = int.from_bytes(buffer[start + 2 : start + head], "big")
    if available < head + length:
        return None
    return buffer[start] & 0x0F, start + head, start + head + length


class Spectator(asyncio.Protocol):
    """One spectator: upgrade, open, join `/state`, then read diffs until the server ends it."""

    def __init__(self, spectators: Spectators, port: int) -> None:
        self.spectators = spectators
        self.port = port
        self.buffer = bytearray()
        self.upgraded = False
        self.joined = asyncio.get_running_loop().create_future()
        self.transport: asyncio.Transport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = cast(asyncio.Transport, transport)  # uvloop's is not a subclass
        self.transport.write(UPGRADE.format(port=self.port).encode())

    def data_received(self, data: bytes) -> None:
        buffer = self.buffer
        buffer += data
        if not self.upgraded:
            end = buffer.find(b"\r\n\r\n")
            if end < 0:
                return
            if not buffer.startswith(b"HTTP/1.1 101"):
                self._fail()
                return
            del buffer[: end + 4]
            self.upgraded = True
        start = 0
        while (found := frame_at(buffer, start)) is not None:
            opcode, begin, end = found
            payload = bytes(buffer[begin:end])
            start = end
            if opcode == 0x1:
                self._packet(payload)
            elif opcode == 0x8:
                self._fail()
                return
        del buffer[:start]

    def _packet(self, payload: bytes) -> None:
        assert self.transport is not None
        if payload == b"2":
            self.transport.write(masked_text(PONG))
        elif payload.startswith(DIFF):
            if self.spectators.measuring:
                self.spectators.diff(payload)
        elif payload.startswith(b"0{"):
            self.transport.write(masked_text(JOIN))
        elif payload.startswith(JOIN) and not self.joined.done():
            self.joined.set_result(True)

    def _fail(self) -> None:
        if not self.joined.done():
            self.joined.set_result(False)
        if self.transport is not None:
            self.transport.close()

    def connection_lost(self, exc: Exception | None) -> None:
        if not self.joined.done():
            self.joined.set_result(False)
        elif self.joined.result():
            self.spectators.lost += 1
            self.spectators.connected -= 1


async def one(spectators: Spectators, port: int, address: str, gate: asyncio.Semaphore) -> None:
    loop = asyncio.get_running_loop()
    async with gate:
        try:
            _, protocol = await asyncio.wait_for(
                loop.create_connection(
                    lambda: Spectator(spectators, port), "127.0.0.1", port, local_addr=(address, 0)
                ),
                CONNECT_S,
            )
            ok = await asyncio.wait_for(protocol.joined, CONNECT_S)
        except (OSError, TimeoutError):
            ok = False
    spectators.opened_one(ok)


async def main(args: argparse.Namespace) -> None:
    ports = [int(p) for p in args.ports.split(",")]
    spectators = Spectators(args.count)
    gate = asyncio.Semaphore(CONNECT_AT_ONCE)
    tasks = [
        asyncio.create_task(one(spectators, ports[i % len(ports)], args.address, gate))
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
    try:
        import uvloop
    except ImportError:
        uvloop = None
    with asyncio.Runner(loop_factory=uvloop.new_event_loop if uvloop else None) as runner:
        runner.run(main(parser.parse_args()))
