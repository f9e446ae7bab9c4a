"""arena/hub/engineio_compat.py against the installed python-socketio/python-engineio, on loopback.

These fail loudly when an upgrade moves the internals the server reads (`eio.sockets`, a socket's
`queue`, `close(wait=False)`), instead of the laggard check or the shutdown silently going wrong.
"""

from __future__ import annotations

import asyncio
import inspect
import time

import aiohttp
import socketio
from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.hub.engineio_compat import backlog, disconnect_all

NAMESPACE = "/compat"


async def start_server() -> tuple[socketio.AsyncServer, TestServer]:
    """A Socket.IO server on loopback that accepts NAMESPACE."""
    sio = socketio.AsyncServer(async_mode="aiohttp", logger=False)
    app = web.Application()
    sio.attach(app)

    @sio.on("connect", namespace=NAMESPACE)
    async def connect(sid: str, environ: dict, auth: object = None) -> None:
        """Accept everyone."""

    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    return sio, server


async def connect_client(server: TestServer) -> socketio.AsyncClient:
    """A python-socketio client on NAMESPACE over websocket."""
    client = socketio.AsyncClient()
    await client.connect(
        str(server.make_url("/")), namespaces=[NAMESPACE], transports=["websocket"]
    )
    return client


async def test_the_internals_read_are_there() -> None:
    sio, server = await start_server()
    client = await connect_client(server)
    try:
        sid = client.get_sid(NAMESPACE)
        eio_sid = sio.manager.eio_sid_from_sid(sid, NAMESPACE)
        assert isinstance(sio.eio.sockets, dict) and eio_sid in sio.eio.sockets
        sock = sio.eio.sockets[eio_sid]
        assert isinstance(sock.queue, asyncio.Queue)
        assert "wait" in inspect.signature(sock.close).parameters
        assert backlog(sio, sid, NAMESPACE) == 0  # a client that reads keeps up
        assert backlog(sio, "no-such-sid", NAMESPACE) == 0
    finally:
        await client.disconnect()
        await server.close()


async def test_backlog_counts_what_a_stalled_client_has_not_read() -> None:
    sio, server = await start_server()
    try:
        async with aiohttp.ClientSession() as http:
            # A raw engine.io websocket that joins NAMESPACE and then never reads again.
            stalled = await http.ws_connect(
                str(server.make_url("/socket.io/?EIO=4&transport=websocket"))
            )
            assert (await stalled.receive_str()).startswith("0")
            await stalled.send_str(f"40{NAMESPACE},")
            joined = await asyncio.wait_for(stalled.receive_str(), 5)
            assert joined.startswith(f"40{NAMESPACE},"), joined
            (sid, _), *_ = sio.manager.get_participants(NAMESPACE, None)
            payload = "x" * 1_000_000  # the socket buffers fill after a few of these
            deadline = time.monotonic() + 10
            while backlog(sio, sid, NAMESPACE) < 5 and time.monotonic() < deadline:
                await sio.emit("big", payload, namespace=NAMESPACE)
                await asyncio.sleep(0.01)
            assert backlog(sio, sid, NAMESPACE) >= 5
            await stalled.close()
    finally:
        await server.close()


async def test_disconnect_all_closes_every_websocket_at_once() -> None:
    sio, server = await start_server()
    client = await connect_client(server)
    gone = asyncio.Event()
    client.on("disconnect", gone.set, namespace=NAMESPACE)
    async with aiohttp.ClientSession() as http:
        # A raw websocket that never answers: only the server can end its connection.
        silent = await http.ws_connect(
            str(server.make_url("/socket.io/?EIO=4&transport=websocket")), autoclose=False
        )
        assert (await silent.receive_str()).startswith("0")
        started = time.monotonic()
        await disconnect_all(sio)
        await asyncio.wait_for(gone.wait(), 5)
        await server.close()  # waits for the websocket handlers: not until the 45 s ping timeout
        assert time.monotonic() - started < 5
        await silent.close()
    await client.disconnect()
