"""Everything a Socket.IO client makes the server hold is bounded: binary attachments (declared
and buffered), events being handled, and how long a silent client is kept. Real server, loopback.
"""

from __future__ import annotations

import asyncio
import logging
import time
from pathlib import Path

import pytest
import socketio
from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.app import build_app
from arena.app.keys import SIO
from arena.config import ConfigError
from arena.hub.engine import (
    MAX_ATTACHMENT_BYTES,
    MAX_ATTACHMENTS,
    MAX_PACKETS_PER_S,
    MAX_PENDING_EVENTS,
    PING_INTERVAL_S,
    PING_TIMEOUT_S,
    SILENT_CLIENT_S,
    ArenaSocketServer,
)
from tests.http_kit import Served, served_config, serving
from tests.raw_ws import binary_frame, frame, raw_socketio, read_frame
from tests.robots_kit import closed_within

ATTACKER = "127.0.0.2"
DOCS = Path(__file__).resolve().parent.parent / "docs" / "security.md"


@pytest.fixture
async def served(pg_database: str, tmp_path: Path):
    """The whole app as `arena serve` runs it."""
    async with serving(served_config(tmp_path), pg_database) as server:
        yield server


async def joined_control(port: int) -> tuple[asyncio.StreamReader, asyncio.StreamWriter]:
    """A raw websocket from ATTACKER, joined to the public `/control` namespace."""
    reader, writer = await raw_socketio(port, ATTACKER)
    writer.write(frame("40/control,"))
    assert (await read_frame(reader)).startswith("40/control,")
    return reader, writer


def violations(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records if "dropped:" in r.getMessage()]


async def test_a_binary_event_declaring_a_billion_attachments_drops_the_client(
    served: Served, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING, "arena.hub.engine")
    reader, writer = await joined_control(served.port)
    writer.write(frame('451000000000-/control,["drive",{"_placeholder":true,"num":0}]'))
    # The probe's flood: 60 kB attachments, well under the packet rate limit, pings answered.
    # Python-socketio buffered every one of them for the event that would never be complete.
    sent = 0
    with_room = 1 / (MAX_PACKETS_PER_S / 4)
    while not reader.at_eof() and sent < 200:
        writer.write(binary_frame(bytes(60_000)) + frame("3"))
        sent += 1
        try:
            await asyncio.wait_for(reader.read(65536), with_room)
        except TimeoutError:
            pass
        except ConnectionError:
            break
    assert sent < 200, "the flood was never cut"
    assert await closed_within(reader, 5.0)
    writer.close()
    assert served.app[SIO].dropped_violating == 1
    lines = violations(caplog)
    assert len(lines) == 1 and "1000000000 attachments" in lines[0], lines


@pytest.mark.parametrize(
    ("declared", "size", "why"),
    [
        (MAX_ATTACHMENTS + 1, 10, "attachments (at most"),
        (MAX_ATTACHMENTS, MAX_ATTACHMENT_BYTES // (MAX_ATTACHMENTS - 1), "bytes in one event"),
    ],
)
async def test_attachments_over_what_any_event_carries_drop_the_client(
    served: Served, caplog: pytest.LogCaptureFixture, declared: int, size: int, why: str
) -> None:
    caplog.set_level(logging.WARNING, "arena.hub.engine")
    reader, writer = await joined_control(served.port)
    placeholders = ",".join(f'{{"_placeholder":true,"num":{i}}}' for i in range(declared))
    writer.write(frame(f'45{declared}-/control,["drive",[{placeholders}]]'))
    for _ in range(declared):
        writer.write(binary_frame(bytes(size)))
    assert await closed_within(reader, 5.0)
    writer.close()
    lines = violations(caplog)
    assert len(lines) == 1 and why in lines[0], lines


async def test_binary_frames_where_no_event_waits_for_them_drop_the_client(
    served: Served, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING, "arena.hub.engine")
    reader, writer = await joined_control(served.port)
    writer.write(binary_frame(b"4" + bytes(1000)))
    assert await closed_within(reader, 5.0)
    writer.close()
    assert len(violations(caplog)) == 1, caplog.text


async def test_a_binary_event_within_the_limits_is_answered(served: Served) -> None:
    client = socketio.AsyncClient(reconnection=False)
    await client.connect(served.url, namespaces=["/control"], transports=["websocket"])
    try:
        answer = await client.call(
            "drive", {"robot": "r1", "left": b"\x00", "right": 1}, namespace="/control", timeout=5
        )
        assert answer["ok"] is False and "left" in answer["error"]
    finally:
        await client.disconnect()
    assert served.app[SIO].dropped_violating == 0


async def test_a_client_that_does_not_wait_for_its_answers_is_dropped() -> None:
    sio = ArenaSocketServer()
    app = web.Application()
    sio.attach(app)
    release = asyncio.Event()
    handling: list[int] = []

    async def slow(sid: str, n: int) -> str:
        handling.append(n)
        await release.wait()
        return "done"

    sio.on("slow", slow, namespace="/slow")
    sio.on("connect", lambda *args: None, namespace="/slow")
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    client = socketio.AsyncClient(reconnection=False)
    gone = asyncio.Event()
    client.on("disconnect", gone.set, namespace="/slow")
    await client.connect(str(server.make_url("/")), namespaces=["/slow"], transports=["websocket"])
    try:
        for n in range(MAX_PENDING_EVENTS * 2):
            await client.emit("slow", n, namespace="/slow")
        await asyncio.wait_for(gone.wait(), 10)
        assert len(handling) == MAX_PENDING_EVENTS
        assert sio.dropped_flooding == 1
    finally:
        release.set()
        await client.disconnect()
        await sio.shutdown()
        await server.close()


async def test_a_silent_client_is_cut_once_its_ping_answer_is_overdue(served: Served) -> None:
    reader, writer = await raw_socketio(served.port, ATTACKER)
    writer.write(frame("40/control,"))
    assert (await read_frame(reader)).startswith("40/control,")
    # Answer two pings, then fall silent (still reading what comes).
    for _ in range(2):
        while (await read_frame(reader)) != "2":
            pass
        writer.write(frame("3"))
    last_answer = time.monotonic()
    assert await closed_within(reader, SILENT_CLIENT_S + 30)
    silent_for = time.monotonic() - last_answer
    writer.close()
    assert silent_for >= SILENT_CLIENT_S - 0.1  # never before its answer is overdue


def test_the_silent_client_time_is_configured_within_bounds(tmp_path: Path) -> None:
    app = build_app(served_config(tmp_path, hub={"silent_client_s": 30}))
    assert app[SIO].eio.ping_interval + app[SIO].eio.ping_timeout == 30
    assert build_app(served_config(tmp_path)).get(SIO).eio.ping_timeout == PING_TIMEOUT_S
    with pytest.raises(ConfigError, match=r"hub\.silent_client_s"):
        served_config(tmp_path, hub={"silent_client_s": 0.5})


def test_the_docs_give_the_silent_client_time_the_server_uses() -> None:
    assert PING_INTERVAL_S + PING_TIMEOUT_S == SILENT_CLIENT_S
    engine = ArenaSocketServer().eio
    assert engine.ping_interval + engine.ping_timeout == SILENT_CLIENT_S
    text = " ".join(DOCS.read_text().split())
    assert f"not heard from for {SILENT_CLIENT_S:g} s" in text, "docs/security.md disagrees"
