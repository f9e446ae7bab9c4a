"""arena/hub/engineio_compat.py against the installed python-socketio/python-engineio, on loopback.

These fail loudly, naming the hook, when an upgrade moves the internals the server overrides or
reads (`HOOKS`, `eio.sockets`, a socket's `queue`, `close(wait=False)`), instead of the limits,
the laggard check or the shutdown silently going wrong.
"""

from __future__ import annotations

import asyncio
import inspect
import time

import aiohttp
import engineio
import socketio
from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.hub.engine import ArenaSocketServer
from arena.hub.engineio_compat import (
    CheckedPacket,
    _EngineServer,
    backlog,
    disconnect_all,
    emit_acked,
    emit_now,
    missing_hooks,
    websocket_text_frame,
)
from tests.polling import eventually

NAMESPACE = "/compat"


async def start_server(
    sio: socketio.AsyncServer | None = None,
) -> tuple[socketio.AsyncServer, TestServer]:
    """A Socket.IO server on loopback (python-socketio's own unless `sio`) that accepts
    NAMESPACE."""
    sio = sio or socketio.AsyncServer(async_mode="aiohttp", logger=False)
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


async def test_emit_now_queues_for_every_client_but_the_skipped_before_anything_else_runs() -> None:
    sio, server = await start_server()
    clients = [await connect_client(server) for _ in range(3)]
    got: list[asyncio.Queue] = [asyncio.Queue() for _ in clients]
    for client, queue in zip(clients, got, strict=True):
        client.on("news", lambda *args, q=queue: q.put_nowait(args), namespace=NAMESPACE)
    try:
        skipped = clients[2].get_sid(NAMESPACE)
        ran: list[str] = []
        asyncio.get_running_loop().call_soon(ran.append, "other work")
        sent = await emit_now(sio, "news", ({"n": 1}, b"\x00\xff"), NAMESPACE, skip=[skipped])
        assert (sent, ran) == (2, [])  # every packet was queued before the loop ran anything
        for queue in got[:2]:
            assert await asyncio.wait_for(queue.get(), 5) == ({"n": 1}, b"\x00\xff")
        one = clients[1].get_sid(NAMESPACE)
        assert await emit_now(sio, "news", "only you", NAMESPACE, one) == 1
        assert await asyncio.wait_for(got[1].get(), 5) == ("only you",)
        await asyncio.sleep(0.2)
        assert got[0].empty() and got[2].empty()
        assert await emit_now(sio, "news", None, "/nobody-here") == 0
    finally:
        for client in clients:
            await client.disconnect()
        await server.close()


async def test_emit_acked_calls_back_with_the_clients_answer() -> None:
    sio, server = await start_server()
    client = await connect_client(server)
    client.on("frame", lambda header, data: {"len": len(data), "seq": header["seq"]},
              namespace=NAMESPACE)  # fmt: skip
    answers: asyncio.Queue = asyncio.Queue()
    try:
        sid = client.get_sid(NAMESPACE)
        ran: list[str] = []
        asyncio.get_running_loop().call_soon(ran.append, "other work")
        frame = ({"seq": 7}, bytes(50_000))
        assert await emit_acked(sio, "frame", frame, sid, NAMESPACE, answers.put_nowait)
        assert ran == []
        assert await asyncio.wait_for(answers.get(), 5) == {"len": 50_000, "seq": 7}
        assert not await emit_acked(sio, "frame", frame, "gone", NAMESPACE, answers.put_nowait)
    finally:
        await client.disconnect()
        await server.close()


def test_every_hook_the_server_overrides_is_in_the_installed_libraries() -> None:
    assert missing_hooks() == []


def test_a_hook_that_is_gone_or_changed_is_named(monkeypatch) -> None:
    monkeypatch.delattr(socketio.AsyncServer, "_handle_event_internal")
    monkeypatch.setattr(engineio.AsyncServer, "_service_task", lambda self, every_s: None)
    assert missing_hooks() == [
        "socketio.async_server.AsyncServer._handle_event_internal is gone "
        "(arena/hub/engineio_compat.py relies on it)",
        "engineio.async_server.AsyncServer._service_task changed its signature: (self, every_s), "
        "where arena/hub/engineio_compat.py expects (self)",
    ]


async def test_the_instance_attributes_read_are_there() -> None:
    # HOOKS has the methods; these are the attributes a live server has.
    sio = ArenaSocketServer()
    assert isinstance(sio.environ, dict) and isinstance(sio._binary_packet, dict)
    assert sio.packet_class is CheckedPacket
    app = web.Application()
    sio.attach(app)
    assert isinstance(sio.eio, _EngineServer) and isinstance(sio.eio.sockets, dict)
    for name in ("service_task_event", "service_task_handle", "ping_interval", "ping_timeout"):
        assert hasattr(sio.eio, name), name
    # engine.io's table of its async mode's parts, whose websocket entry the server replaces.
    assert isinstance(sio.eio._async, dict) and "websocket" in sio.eio._async
    # An idle socket is one whose writer waits on its queue: asyncio.Queue's waiting getters.
    queue: asyncio.Queue[int] = asyncio.Queue()
    waiting = asyncio.ensure_future(queue.get())
    await asyncio.sleep(0)
    assert len(queue._getters) == 1  # type: ignore[attr-defined]
    waiting.cancel()


async def _joined(
    http: aiohttp.ClientSession, server: TestServer
) -> aiohttp.ClientWebSocketResponse:
    """A raw engine.io websocket (offering permessage-deflate, as browsers do) in NAMESPACE."""
    ws = await http.ws_connect(
        str(server.make_url("/socket.io/?EIO=4&transport=websocket")), compress=15
    )
    assert (await ws.receive_str()).startswith("0")
    await ws.send_str(f"40{NAMESPACE},")
    joined = await asyncio.wait_for(ws.receive_str(), 5)
    assert joined.startswith(f"40{NAMESPACE},"), joined
    return ws


async def _events(ws: aiohttp.ClientWebSocketResponse, count: int) -> list[str]:
    """The next `count` event frames (engine.io pings answered on the way)."""
    got: list[str] = []
    while len(got) < count:
        message = await asyncio.wait_for(ws.receive(), 10)
        if message.type is aiohttp.WSMsgType.TEXT and message.data == "2":
            await ws.send_str("3")
        elif message.type is aiohttp.WSMsgType.TEXT:
            got.append(message.data)
        elif message.type is aiohttp.WSMsgType.BINARY:
            got.append(f"<{len(message.data)} bytes>")
        else:
            raise AssertionError(f"websocket ended: {message}")
    return got


def test_a_text_frame_is_framed_as_rfc6455_says() -> None:
    assert websocket_text_frame("42") == b"\x81\x0242"
    assert websocket_text_frame("x" * 200)[:4] == b"\x81\x7e\x00\xc8"
    assert websocket_text_frame("x" * 70000)[:10] == b"\x81\x7f" + (70000).to_bytes(8, "big")
    assert websocket_text_frame("é") == b"\x81\x02\xc3\xa9"  # the length counts bytes


async def test_emit_now_writes_one_frame_to_idle_websockets_and_keeps_the_order() -> None:
    sio, server = await start_server(ArenaSocketServer(silent_client_s=60))  # no ping between
    eio = sio.eio
    assert isinstance(eio, _EngineServer)
    try:
        async with aiohttp.ClientSession() as http:
            clients = [await _joined(http, server) for _ in range(3)]
            # No permessage-deflate: one frame's bytes are right for every socket.
            assert all(ws.compress == 0 for ws in clients)
            await eventually(lambda: len(eio.websockets_open) == 3)
            await eventually(lambda: all(s.queue._getters for s in eio.sockets.values()))
            assert await emit_now(sio, "news", {"n": 1}, NAMESPACE) == 3
            assert (eio.frames_written, eio.frames_queued) == (3, 0)  # straight to each socket
            # A binary event takes engine.io's queue; the text after it waits behind it there.
            await emit_now(sio, "news", ({"n": 2}, b"\x00\xff"), NAMESPACE)
            await emit_now(sio, "news", {"n": 3}, NAMESPACE)
            assert eio.frames_queued == 3
            for ws in clients:
                assert await _events(ws, 4) == [
                    f'42{NAMESPACE},["news",{{"n":1}}]',
                    f'451-{NAMESPACE},["news",{{"n":2}},{{"_placeholder":true,"num":0}}]',
                    "<2 bytes>",
                    f'42{NAMESPACE},["news",{{"n":3}}]',
                ]
            await eventually(lambda: all(s.queue._getters for s in eio.sockets.values()))
            await emit_now(sio, "news", {"n": 4}, NAMESPACE)
            assert eio.frames_written == 6
            # A writer idle for half of its timeout (engine.io's writer closes the websocket
            # when its queue stays empty for ping_interval + ping_timeout) gets the next one.
            for opened in eio.websockets_open.values():
                opened.writer_sent -= eio.writer_idle_s + 1
            await emit_now(sio, "news", {"n": 5}, NAMESPACE)
            assert (eio.frames_written, eio.frames_queued) == (6, 6)
            for ws in clients:
                assert await _events(ws, 2) == [
                    f'42{NAMESPACE},["news",{{"n":4}}]',
                    f'42{NAMESPACE},["news",{{"n":5}}]',
                ]
            await eventually(lambda: all(s.queue._getters for s in eio.sockets.values()))
            await emit_now(sio, "news", {"n": 6}, NAMESPACE)
            assert eio.frames_written == 9  # the writer wrote again: straight to the socket
            for ws in clients:
                assert await _events(ws, 1) == [f'42{NAMESPACE},["news",{{"n":6}}]']
                await ws.close()
            await eventually(lambda: not eio.websockets_open)
    finally:
        await server.close()


async def test_a_websocket_that_stops_reading_gets_its_frames_queued_and_counted() -> None:
    sio, server = await start_server(ArenaSocketServer(silent_client_s=60))
    eio = sio.eio
    assert isinstance(eio, _EngineServer)
    try:
        async with aiohttp.ClientSession() as http:
            stalled = await _joined(http, server)  # and never reads again
            (sid, _), *_ = sio.manager.get_participants(NAMESPACE, None)
            payload = "x" * 100_000
            deadline = time.monotonic() + 10
            while backlog(sio, sid, NAMESPACE) < 5 and time.monotonic() < deadline:
                await emit_now(sio, "big", payload, NAMESPACE)
                await asyncio.sleep(0.01)
            # Once the connection's buffers are full, what follows waits in engine.io's queue,
            # where the laggard check sees it.
            assert backlog(sio, sid, NAMESPACE) >= 5
            assert eio.frames_queued >= 5
            await stalled.close()
    finally:
        await server.close()
