"""The connection gate of the HTTP runner against the real app on loopback: a connection over
the caps is cut before aiohttp makes anything for it, and connections that never send a request
cannot pile up beyond a cap shared by all addresses (the oldest is cut).

The attackers connect from 127.0.0.2 and 127.0.0.3, everyone else from 127.0.0.1.
"""

from __future__ import annotations

import asyncio
import gc
import json
import logging
from pathlib import Path

import pytest
import socketio
from aiohttp import ClientSession

from arena.http.runner import LINGER_S
from tests.http_kit import Served, served_config, serving
from tests.polling import eventually
from tests.robots_kit import closed_within

PER_ADDRESS = 16
PENDING = 24


@pytest.fixture
async def served(pg_database: str, tmp_path: Path):
    """The whole app: 16 connections per address, 24 waiting for a request in all."""
    config = served_config(tmp_path, server={"max_connections_per_address": PER_ADDRESS})
    async with serving(config, pg_database, pending=PENDING) as server:
        yield server


async def open_from(address: str, port: int) -> tuple[asyncio.StreamReader, asyncio.StreamWriter]:
    """A raw TCP connection to 127.0.0.1:`port` from `address`."""
    return await asyncio.open_connection("127.0.0.1", port, local_addr=(address, 0))


async def health_ok(server: Served) -> bool:
    """One /health from 127.0.0.1 on a fresh connection answers 200."""
    async with ClientSession() as http, http.get(f"{server.url}/health") as response:
        return response.status == 200


def aiohttp_handlers(server: Served) -> int:
    """Connections aiohttp's server made a request handler for and still tracks."""
    return len(server.runner._server.connections)  # type: ignore[union-attr]


async def test_connections_over_the_address_cap_never_reach_aiohttp(
    served: Served, caplog: pytest.LogCaptureFixture
) -> None:
    guard = served.runner.guard
    held = [await open_from("127.0.0.2", served.port) for _ in range(PER_ADDRESS)]
    await eventually(lambda: guard.open == PER_ADDRESS)
    refused = [await open_from("127.0.0.2", served.port) for _ in range(200)]
    assert all(await asyncio.gather(*(closed_within(r, 5.0) for r, _ in refused)))
    assert guard.refused == 200
    # aiohttp made a handler for the admitted connections only; no task of a handler whose
    # connection was gone before it ran (an AssertionError traceback each, on garbage collection).
    assert aiohttp_handlers(served) == PER_ADDRESS
    gc.collect()
    await asyncio.sleep(0.05)
    assert "Task exception was never retrieved" not in caplog.text
    assert not [r for r in caplog.records if r.levelno >= logging.ERROR], caplog.text[:2000]
    assert await health_ok(served)
    for _, writer in held + refused:
        writer.close()
    await eventually(lambda: guard.open == 0 and aiohttp_handlers(served) == 0)


async def test_connections_without_a_request_are_capped_across_addresses(served: Served) -> None:
    guard = served.runner.guard
    # A client in the middle of something is not pending: a Socket.IO websocket.
    browser = socketio.AsyncClient(reconnection=False)
    await browser.connect(served.url, namespaces=["/state"], transports=["websocket"])
    first = [await open_from("127.0.0.2", served.port) for _ in range(PER_ADDRESS)]
    await eventually(lambda: guard.pending == PER_ADDRESS)
    second = [await open_from("127.0.0.3", served.port) for _ in range(PER_ADDRESS)]
    # Two addresses, each within its own cap, hold 32 idle connections: the 8 oldest are cut.
    over = 2 * PER_ADDRESS - PENDING
    assert all(await asyncio.gather(*(closed_within(r, 5.0) for r, _ in first[:over])))
    await eventually(lambda: guard.pending == PENDING)
    assert guard.evicted == over
    # A real client still gets in (its connection takes the place of the oldest idle one).
    assert await health_ok(served)
    assert guard.evicted == over + 1
    assert browser.connected
    assert guard.pending <= PENDING
    for _, writer in first + second:
        writer.close()
    await eventually(lambda: guard.pending == 0)
    assert await health_ok(served)
    await browser.disconnect()


async def test_a_refused_body_does_not_keep_its_handler_after_the_client_left(
    served: Served,
) -> None:
    """Socket.IO refuses a polling POST that declares more than it accepts without reading it;
    aiohttp lingers to read it, but not for long once the client is gone."""
    url = f"{served.url}/socket.io/?EIO=4&transport=polling"
    async with ClientSession() as http, http.get(url) as r:
        sid = json.loads((await r.text())[1:])["sid"]
    for _ in range(PER_ADDRESS):
        reader, writer = await open_from("127.0.0.2", served.port)
        writer.write(
            f"POST /socket.io/?EIO=4&transport=polling&sid={sid} HTTP/1.1\r\n"
            "Host: 127.0.0.1\r\nContent-Type: text/plain\r\nContent-Length: 2000000\r\n\r\n4".encode()
        )
        assert (await reader.readuntil(b"\r\n")).startswith(b"HTTP/1.1 4")
        writer.close()
    await eventually(lambda: aiohttp_handlers(served) == 0, LINGER_S + 3.0)
    assert await health_ok(served)
