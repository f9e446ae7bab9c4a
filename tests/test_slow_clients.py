"""Slow and broken clients against the real server: half-open connections, bodies that never come,
connection hoarding, garbage Socket.IO packets, a /state client that stops reading, shutdown.

The attacker connects from 127.0.0.2, everyone else from 127.0.0.1: two hosts of one LAN.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import socketio
from aiohttp import ClientSession

from arena.app.keys import SIO
from arena.http.guard import BODY_TIMEOUT_S, MAX_BODY_BYTES
from arena.http.runner import HEADER_TIMEOUT_S, LINGER_S
from arena.hub.engine import MAX_MALFORMED, MAX_MESSAGE_BYTES, PING_INTERVAL_S, PING_TIMEOUT_S
from tests.http_kit import Served, served_config, serving
from tests.polling import eventually
from tests.raw_ws import frame, raw_socketio, raw_upgraded_socketio, read_frame
from tests.robots_kit import closed_within

ATTACKER = "127.0.0.2"
REPO = Path(__file__).resolve().parent.parent


@pytest.fixture
async def served(pg_database: str, tmp_path: Path):
    """The whole app, at most 16 connections per address."""
    config = served_config(tmp_path, server={"max_connections_per_address": 16})
    async with serving(config, pg_database) as server:
        yield server


async def health_ms(server: Served) -> float:
    """Milliseconds for one /health from 127.0.0.1 (a fresh connection); fails unless 200."""
    started = time.perf_counter()
    async with ClientSession() as http, http.get(f"{server.url}/health") as response:
        assert response.status == 200
        assert (await response.json())["status"] == "ok"
    return (time.perf_counter() - started) * 1000


async def open_from(address: str, port: int) -> tuple[asyncio.StreamReader, asyncio.StreamWriter]:
    """A raw TCP connection to 127.0.0.1:`port` from `address`."""
    return await asyncio.open_connection("127.0.0.1", port, local_addr=(address, 0))


async def test_half_open_connections_are_cut_and_the_cap_holds(served: Served) -> None:
    idle = [await open_from(ATTACKER, served.port) for _ in range(8)]
    dripping = [await open_from(ATTACKER, served.port) for _ in range(8)]
    for _, writer in dripping:
        writer.write(b"GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ")
    # The address is at its cap: one more is cut at once; another address is not affected.
    reader, _ = await open_from(ATTACKER, served.port)
    assert await closed_within(reader, 1.0)
    assert served.runner.guard.refused >= 1
    assert await health_ms(served) < 500
    started = time.monotonic()
    for _, writer in dripping:
        writer.write(b"a")  # a byte now and then does not buy more time
    results = await asyncio.gather(
        *(closed_within(r, HEADER_TIMEOUT_S + 2) for r, _ in idle + dripping)
    )
    assert all(results)
    assert time.monotonic() - started < HEADER_TIMEOUT_S + 2
    # Only what /health may still hold stays counted.
    await eventually(lambda: served.runner.guard.open <= 1)
    for _, writer in idle + dripping:
        writer.close()
    assert await health_ms(served) < 500


async def test_a_body_that_never_comes_is_answered_and_memory_is_not_held(served: Served) -> None:
    reader, writer = await open_from(ATTACKER, served.port)
    writer.write(
        b"POST /api/operator/login HTTP/1.1\r\nHost: 127.0.0.1\r\n"
        b"Content-Type: application/json\r\nContent-Length: 500\r\n\r\n{"
    )
    started = time.monotonic()
    async with asyncio.timeout(BODY_TIMEOUT_S + 3):
        answer = await reader.read(65536)
    assert answer.startswith(b"HTTP/1.1 408"), answer[:200]
    assert BODY_TIMEOUT_S - 0.5 < time.monotonic() - started < BODY_TIMEOUT_S + 2
    writer.close()

    # Bodies declared over what their route takes are refused at once, unread, and closed: a
    # Socket.IO polling POST over MAX_MESSAGE_BYTES (of a live session), anything over 1 MB.
    async with ClientSession() as http:
        async with http.get(f"{served.url}/socket.io/?EIO=4&transport=polling") as r:
            text = await r.text()
        sid = json.loads(text[1:])["sid"]
    refused = [
        (f"/socket.io/?EIO=4&transport=polling&sid={sid}", "text/plain", MAX_MESSAGE_BYTES + 1),
        (f"/socket.io/?EIO=4&transport=polling&sid={sid}", "text/plain", 2_000_000),
        ("/api/operator/login", "application/json", MAX_BODY_BYTES + 1),
    ]
    for path, content_type, declared in refused:
        reader, writer = await open_from(ATTACKER, served.port)
        writer.write(
            f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: {content_type}\r\n"
            f"Content-Length: {declared}\r\n\r\n4".encode()
        )
        async with asyncio.timeout(BODY_TIMEOUT_S - 1):
            answer = await reader.readuntil(b"\r\n\r\n")
        assert answer.startswith(b"HTTP/1.1 413"), (path, answer[:200])
        assert b"Connection: close" in answer, answer
        assert await closed_within(reader, LINGER_S + 2)
        writer.close()
    assert await health_ms(served) < 500


async def test_a_client_sending_garbage_packets_is_dropped(served: Served, caplog) -> None:
    reader, writer = await raw_socketio(served.port, ATTACKER)
    writer.write(frame("40/control,"))
    assert (await read_frame(reader)).startswith("40/control,")
    for i in range(MAX_MALFORMED * 20):
        writer.write(frame(f"4{9 - i % 3}garbage{i}"))  # socket.io packet types 7-9 do not exist
    assert await closed_within(reader, 3.0)
    writer.close()
    tracebacks = caplog.text.count("Traceback")
    assert tracebacks <= 1, caplog.text[:2000]
    assert served.app[SIO].dropped_malformed == 1
    # Everyone else still connects and is answered.
    client = socketio.AsyncClient(reconnection=False)
    await client.connect(served.url, namespaces=["/control"], transports=["websocket"])
    assert (await client.call("stop", namespace="/control", timeout=2)) == {"ok": False}
    await client.disconnect()


async def test_a_state_client_that_stops_reading_is_dropped_in_about_3_s(served: Served) -> None:
    sio = served.app[SIO]
    reader, writer = await raw_socketio(served.port, ATTACKER, rcvbuf=4096)
    writer.write(frame("40/state,"))
    while not (await read_frame(reader)).startswith("40/state,"):  # the snapshot may come first
        pass
    await asyncio.sleep(0.1)
    assert len(list(sio.manager.get_participants("/state", None))) == 1
    started = time.monotonic()  # from here on it reads nothing and answers no ping
    reading = socketio.AsyncClient(reconnection=False)
    await reading.connect(served.url, namespaces=["/state"], transports=["websocket"])
    while len(list(sio.manager.get_participants("/state", None))) > 1:
        assert time.monotonic() - started < PING_INTERVAL_S + PING_TIMEOUT_S + 1.5
        await asyncio.sleep(0.05)
    assert time.monotonic() - started > PING_INTERVAL_S
    # Its connection is cut too, not left to wait for a close frame that never comes.
    assert await closed_within(reader, 1.5)
    await asyncio.sleep(PING_INTERVAL_S + PING_TIMEOUT_S)
    assert reading.connected  # a client that reads (and answers pings) stays
    await reading.disconnect()
    writer.close()


async def test_an_upgraded_client_that_stops_answering_loses_its_connection(
    served: Served,
) -> None:
    """Polling first, then the websocket upgrade (as a browser connects): after the ping timeout
    the websocket's own TCP connection is cut, not left to wait for a close frame."""
    sio = served.app[SIO]
    async with ClientSession() as http:
        async with http.get(f"{served.url}/socket.io/?EIO=4&transport=polling") as r:
            sid = json.loads((await r.text())[1:])["sid"]
        async with http.post(
            f"{served.url}/socket.io/?EIO=4&transport=polling&sid={sid}", data="40/state,"
        ) as r:
            assert r.status == 200
    reader, writer = await raw_upgraded_socketio(served.port, sid, ATTACKER, rcvbuf=4096)
    await eventually(lambda: len(list(sio.manager.get_participants("/state", None))) == 1)
    started = time.monotonic()  # from here on it reads nothing and answers no ping
    await eventually(
        lambda: not list(sio.manager.get_participants("/state", None)),
        PING_INTERVAL_S + PING_TIMEOUT_S + 5,
    )
    assert time.monotonic() - started > PING_INTERVAL_S
    assert await closed_within(reader, 1.5)
    writer.close()


async def test_a_flooding_socketio_client_is_dropped_and_health_recovers(served: Served) -> None:
    sio = served.app[SIO]
    flooder = socketio.AsyncClient(reconnection=False)
    await flooder.connect(served.url, namespaces=["/control"], transports=["websocket"])
    sent = 0
    with contextlib.suppress(socketio.exceptions.BadNamespaceError):
        while sent < 20_000 and flooder.connected:
            await flooder.emit("stop", namespace="/control")
            sent += 1
            if sent % 100 == 0:
                await asyncio.sleep(0)
    await eventually(lambda: sio.dropped_flooding == 1, 5.0)
    assert sent < 20_000 or not flooder.connected
    assert await health_ms(served) < 500
    # A browser at a browser's pace is not affected.
    browser = socketio.AsyncClient(reconnection=False)
    await browser.connect(served.url, namespaces=["/control"], transports=["websocket"])
    for _ in range(40):
        assert (await browser.call("stop", namespace="/control", timeout=2)) == {"ok": False}
        await asyncio.sleep(0.05)
    assert browser.connected
    await browser.disconnect()
    with contextlib.suppress(Exception):
        await flooder.disconnect()


@pytest.mark.slow
def test_shutdown_takes_under_2_s_whatever_the_clients_do(pg_database: str, tmp_path: Path) -> None:
    config = tmp_path / "arena.toml"
    config.write_text("[operator]\npassword = 'correct horse battery'\n")
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    env = {**os.environ, "ARENA_DATABASE_URL": pg_database}
    process = subprocess.Popen(
        [sys.executable, "-m", "arena", "serve", "--config", str(config), "--port", str(port),
         "--data-dir", str(tmp_path / "data")],
        cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        asyncio.run(_attack_then_stop(process, port))
    finally:
        if process.poll() is None:
            process.kill()
    output = process.stdout.read() if process.stdout else ""
    assert process.returncode == 0, output
    assert "Traceback" not in output


async def _attack_then_stop(process: subprocess.Popen, port: int) -> None:
    """Wait for the server, open every kind of bad client, SIGTERM, and time the exit."""
    deadline = time.monotonic() + 30
    while True:
        try:
            async with ClientSession() as http, http.get(f"http://127.0.0.1:{port}/health") as r:
                if r.status == 200:
                    break
        except OSError:
            pass
        assert time.monotonic() < deadline and process.poll() is None, "server did not start"
        await asyncio.sleep(0.2)
    held = []
    for _ in range(20):
        held.append(await open_from(ATTACKER, port))  # idle
    for _ in range(10):
        reader, writer = await open_from(ATTACKER, port)
        writer.write(
            b"POST /api/operator/login HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            b"Content-Type: application/json\r\nContent-Length: 100000\r\n\r\n{"
        )
        held.append((reader, writer))
    held.append(await raw_socketio(port, ATTACKER, rcvbuf=4096))  # reads nothing
    listener = socketio.AsyncClient(reconnection=False)
    await listener.connect(f"http://127.0.0.1:{port}", namespaces=["/state"])
    await asyncio.sleep(0.3)
    started = time.monotonic()
    process.send_signal(signal.SIGTERM)
    while process.poll() is None:
        assert time.monotonic() - started < 2.0, "shutdown took 2 s or more"
        await asyncio.sleep(0.02)
    for _, writer in held:
        with contextlib.suppress(Exception):
            writer.close()
    with contextlib.suppress(Exception):
        await listener.disconnect()
