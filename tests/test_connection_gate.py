"""The connection gate of the HTTP runner against the real app on loopback: a connection over
the caps is cut before aiohttp makes anything for it, an admitted one gets aiohttp's handler only
once it sends something, and connections that never send a request cannot pile up beyond a cap
shared by all addresses (the oldest is cut) nor stay beyond the header deadline.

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
    # aiohttp made nothing for the refused connections, nor for the admitted ones that have sent
    # nothing yet; a connection gets its handler with its first bytes. No task of a handler whose
    # connection was gone before it ran (an AssertionError traceback each, on garbage collection).
    assert aiohttp_handlers(served) == 0
    for _, writer in held[: PER_ADDRESS // 2]:
        writer.write(b"GET /health HTTP/1.1\r\n")
    await eventually(lambda: aiohttp_handlers(served) == PER_ADDRESS // 2)
    assert guard.pending == PER_ADDRESS  # a request line is not a request yet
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


async def test_connections_that_send_nothing_are_cut_at_the_header_deadline(
    served: Served,
) -> None:
    guard = served.runner.guard
    guard.header_timeout_s = 1.0  # the deadline of the connections opened from now on
    silent = [await open_from("127.0.0.2", served.port) for _ in range(4)]
    dripping = [await open_from("127.0.0.2", served.port) for _ in range(4)]
    for _, writer in dripping:
        writer.write(b"GET /health HTTP/1.1\r\nX-Slow: ")  # handed to aiohttp, no request yet
    await eventually(lambda: aiohttp_handlers(served) == 4)
    started = asyncio.get_running_loop().time()
    assert all(await asyncio.gather(*(closed_within(r, 3.0) for r, _ in silent + dripping)))
    assert asyncio.get_running_loop().time() - started < 2.0
    assert guard.timed_out == 8
    await eventually(lambda: guard.open == 0 and guard.pending == 0)
    # A client that sends its request in time is served, and its keep-alive connection is not
    # cut by the first request's deadline.
    async with ClientSession() as http:
        for _ in range(3):
            async with http.get(f"{served.url}/health") as response:
                assert response.status == 200
            await asyncio.sleep(0.5)
    assert guard.timed_out == 8
    for _, writer in silent + dripping:
        writer.close()


def request_handler_tasks() -> int:
    """Request handlers of aiohttp still running (serving, or lingering to read a body)."""
    return sum(
        "RequestHandler.start" in getattr(task.get_coro(), "__qualname__", "")
        for task in asyncio.all_tasks()
    )


async def test_a_refused_body_does_not_keep_its_handler_after_the_client_left(
    pg_database: str, tmp_path: Path
) -> None:
    """A request that declares more than its route takes is answered 413 unread; aiohttp lingers
    to read the body (so the client sees the answer), but not once the client has gone."""
    config = served_config(tmp_path, server={"max_connections_per_address": PER_ADDRESS})
    # A linger far longer than the test waits: what ends each one is its client leaving.
    async with serving(config, pg_database, linger_s=60.0) as served:
        url = f"{served.url}/socket.io/?EIO=4&transport=polling"
        async with ClientSession() as http, http.get(url) as r:
            sid = json.loads((await r.text())[1:])["sid"]
        await eventually(lambda: request_handler_tasks() == 0)
        clients = []
        for _ in range(PER_ADDRESS):
            reader, writer = await open_from("127.0.0.2", served.port)
            writer.write(
                f"POST /socket.io/?EIO=4&transport=polling&sid={sid} HTTP/1.1\r\nHost: 127.0.0.1"
                "\r\nContent-Type: text/plain\r\nContent-Length: 2000000\r\n\r\n4".encode()
            )
            assert (await reader.readuntil(b"\r\n")).startswith(b"HTTP/1.1 413")
            clients.append(writer)
        # Answered, the clients still there: their handlers linger, reading.
        await asyncio.sleep(0.2)
        assert request_handler_tasks() == PER_ADDRESS
        for writer in clients:
            writer.close()
        await eventually(lambda: request_handler_tasks() == 0 and aiohttp_handlers(served) == 0)
        assert served.runner.guard.open == 0
        assert await health_ok(served)


async def test_an_address_gets_a_few_requests_served_at_once_the_rest_wait_their_turn(
    served: Served,
) -> None:
    """Connections of one address whose requests are in service (here: half-sent, so they stay
    in service) take that address's turns; its next ones wait unread, another address is served
    at once, and a waiting one is served as soon as a turn frees."""
    guard = served.runner.guard
    cap = guard.in_service_cap
    busy = [await open_from("127.0.0.2", served.port) for _ in range(cap)]
    for _, writer in busy:
        writer.write(b"GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\n")  # the blank line is missing
    await eventually(lambda: guard.in_service("127.0.0.2") == cap)
    reader, writer = await open_from("127.0.0.2", served.port)
    writer.write(b"GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
    await eventually(lambda: guard.waiting == 1)
    assert aiohttp_handlers(served) == cap  # the waiting one has none yet
    assert await health_ok(served)  # from 127.0.0.1: not behind 127.0.0.2's queue
    with pytest.raises(TimeoutError):
        async with asyncio.timeout(0.3):
            await reader.read(1)
    busy[0][1].write(b"\r\n")  # one request completes and is answered: the waiting one's turn
    assert (await busy[0][0].readuntil(b"\r\n")).startswith(b"HTTP/1.1 200")
    async with asyncio.timeout(5):
        assert (await reader.readuntil(b"\r\n")).startswith(b"HTTP/1.1 200")
    assert guard.waiting == 0
    for _, w in [*busy, (reader, writer)]:
        w.close()
    await eventually(lambda: guard.open == 0 and guard.in_service("127.0.0.2") == 0)
