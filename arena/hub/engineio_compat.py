"""Every python-socketio/python-engineio internal the server touches, in this one module.

python-socketio has no public call for "how far behind is this client", "close this connection
now", "what did this client send before it was decoded" or "check the pings more often", so the
server reaches into the libraries here and nowhere else:

- `CompatSocketServer` overrides four private hooks of `socketio.AsyncServer`
  (`_handle_eio_message`, `_handle_eio_disconnect`, `_handle_event_internal`,
  `_engineio_server_class`) and hands them on as `receive_packet`, `client_gone`,
  `event_starting` / `event_done`, which `arena.hub.engine` implements without knowing the
  library;
- `_EngineServer` records each session's websocket request (`handle_request`) and replaces
  engine.io's `_service_task`, which checks every client's ping once per `ping_timeout` (2 s
  late at worst), with a sweep every `sweep_s`;
- `CheckedPacket` (a `serializer`, python-socketio's public extension point) overrides
  `Packet.decode` and `Packet.add_attachment`, whose return values are not documented;
- `EmitOnceRedisManager` overrides `AsyncPubSubManager._handle_emit` (a message another process
  published) so that it is delivered with `emit_now`: python-socketio's own delivery makes a task
  per recipient per message, which for hundreds of spectators is most of a spectator process's CPU;
- `backlog`, `is_open`, `disconnect_all`, `emit_now` and `emit_acked` read `AsyncServer.eio.sockets`
  (engine.io sid -> socket), each socket's `queue` (the unbounded asyncio.Queue its writer task
  drains) and `manager._generate_ack_id`. python-socketio's `emit` makes one task per recipient and
  waits for all of them, so a send to one client yields to the loop and the next client waits behind
  whatever runs meanwhile; `emit_now` and `emit_acked` queue the packets on each socket directly,
  encoded once, without yielding;
- `_WebSocketDriver` replaces engine.io's aiohttp websocket (the `websocket` entry of the
  server's `_async` table, which `AsyncSocket._upgrade_websocket` instantiates with the socket's
  bound `_websocket_handler`): the same, but without permessage-deflate and known to the server
  while it is open (`_EngineServer.websockets_open`), so that `emit_now` writes one text packet,
  framed once, straight to every idle websocket's transport. engine.io's own path is a queue per
  socket, drained by a writer task woken per message (through `asyncio.wait_for`, one task more),
  then aiohttp framing the same bytes again for each: at 30 diffs a second to 500 spectators that
  was most of a process's CPU. A socket counts as idle when its queue is empty and its writer is
  waiting on it (`asyncio.Queue._getters`, the waiting `get`): everything queued before has then
  been written, so a frame written now keeps its order. Anything else (a binary event, a socket
  still polling, upgrading, closing, a writer with packets in hand, a transport with
  `DIRECT_BUFFER_BYTES` not yet sent, a writer that has written nothing for half of the
  `ping_interval + ping_timeout` after which it gives up on an empty queue) takes engine.io's
  queue as before, so `backlog` still sees a client that stopped reading.

`HOOKS` lists each of them with the parameters the code relies on; `missing_hooks()` says, by name,
which the installed libraries no longer have (tests/test_engineio_compat.py fails on any). The
versions are pinned in pyproject.toml to the majors these were written against.
"""

from __future__ import annotations

import asyncio
import contextlib
import inspect
import struct
import time
from collections.abc import Callable, Collection
from dataclasses import dataclass
from typing import Any

import engineio
import socketio
from aiohttp import web
from engineio import async_socket as eio_socket
from engineio import packet as eio_packet
from engineio.async_drivers import aiohttp as eio_aiohttp
from socketio import async_pubsub_manager
from socketio import packet as sio_packet


@dataclass(frozen=True, slots=True)
class Hook:
    """A private attribute of a library class that this module overrides or calls."""

    owner: type
    name: str
    parameters: tuple[str, ...] | None  # None: not a function (an attribute read)

    def problem(self) -> str | None:
        """Why the installed library does not fit (None: it does)."""
        where = f"{self.owner.__module__}.{self.owner.__qualname__}.{self.name}"
        if self.parameters is None:
            return None  # instance attributes are checked on a live server by the tests
        found = inspect.getattr_static(self.owner, self.name, None)
        if found is None:
            return f"{where} is gone (arena/hub/engineio_compat.py relies on it)"
        if isinstance(found, staticmethod | classmethod):
            found = found.__func__
        if not callable(found):
            return f"{where} is no longer a function (arena/hub/engineio_compat.py calls it)"
        have = tuple(inspect.signature(found).parameters)
        if have != self.parameters:
            return (
                f"{where} changed its signature: ({', '.join(have)}), "
                f"where arena/hub/engineio_compat.py expects ({', '.join(self.parameters)})"
            )
        return None


HOOKS = (
    Hook(socketio.AsyncServer, "_handle_eio_message", ("self", "eio_sid", "data")),
    Hook(socketio.AsyncServer, "_handle_eio_disconnect", ("self", "eio_sid", "reason")),
    Hook(socketio.AsyncServer, "_engineio_server_class", ("self",)),
    Hook(
        socketio.AsyncServer,
        "_handle_event_internal",
        ("self", "server", "sid", "eio_sid", "data", "namespace", "id"),
    ),
    Hook(socketio.AsyncServer, "_send_packet", ("self", "eio_sid", "pkt")),
    Hook(sio_packet.Packet, "decode", ("self", "encoded_packet")),
    Hook(sio_packet.Packet, "add_attachment", ("self", "attachment")),
    Hook(socketio.AsyncManager, "_generate_ack_id", ("self", "sid", "callback")),
    Hook(async_pubsub_manager.AsyncPubSubManager, "_handle_emit", ("self", "message")),
    Hook(engineio.AsyncServer, "handle_request", ("self", "args", "kwargs")),
    Hook(engineio.AsyncServer, "_service_task", ("self",)),
    Hook(engineio.AsyncServer, "create_event", ("self", "args", "kwargs")),
    Hook(engineio.AsyncServer, "send_packet", ("self", "sid", "pkt")),
    Hook(eio_socket.AsyncSocket, "check_ping_timeout", ("self",)),
    Hook(eio_socket.AsyncSocket, "close", ("self", "wait", "abort", "reason")),
    Hook(eio_socket.AsyncSocket, "_upgrade_websocket", ("self", "environ")),
    Hook(eio_socket.AsyncSocket, "_websocket_handler", ("self", "ws")),
    Hook(eio_aiohttp.WebSocket, "__init__", ("self", "handler", "server")),
    Hook(eio_aiohttp.WebSocket, "__call__", ("self", "environ")),
    Hook(eio_aiohttp.WebSocket, "send", ("self", "message")),
    Hook(asyncio.Queue, "_getters", None),
)


def missing_hooks() -> list[str]:
    """What of HOOKS the installed python-socketio/python-engineio lack, one sentence each."""
    return [problem for hook in HOOKS if (problem := hook.problem()) is not None]


class ProtocolViolation(ValueError):
    """A packet no client of ours sends (the client is dropped at once, not counted as noise)."""


class CheckedPacket(sio_packet.Packet):
    """python-socketio's packet with limits on what a binary event may declare and buffer."""

    max_attachments = 8
    max_attachment_bytes = 256 * 1024

    def decode(self, encoded_packet: Any) -> int:
        """Refuse a declared attachment count over `max_attachments` before parsing anything."""
        if isinstance(encoded_packet, bytes | bytearray):
            raise ProtocolViolation("a binary frame where a packet was due")
        declared = _declared_attachments(encoded_packet)
        if declared > self.max_attachments:
            raise ProtocolViolation(
                f"a binary event declaring {declared} attachments (at most {self.max_attachments})"
            )
        self.attachment_bytes = 0
        count: int = super().decode(encoded_packet)
        return count

    def add_attachment(self, attachment: Any) -> bool:
        """Refuse attachments whose bytes together exceed `max_attachment_bytes`."""
        if not isinstance(attachment, bytes | bytearray):
            raise ProtocolViolation("a text packet where a binary attachment was due")
        self.attachment_bytes = getattr(self, "attachment_bytes", 0) + len(attachment)
        if self.attachment_bytes > self.max_attachment_bytes:
            raise ProtocolViolation(
                f"binary attachments over {self.max_attachment_bytes} bytes in one event"
            )
        done: bool = super().add_attachment(attachment)
        return done


def _declared_attachments(encoded: Any) -> int:
    """The attachment count a BINARY_EVENT/BINARY_ACK header declares (`51-[...]`); 0 otherwise."""
    if not isinstance(encoded, str) or encoded[:1] not in ("5", "6"):
        return 0
    dash = encoded.find("-", 1, 32)
    digits = encoded[1:dash] if dash > 1 else ""
    return int(digits) if digits.isdigit() else 0


DIRECT_BUFFER_BYTES = 64 * 1024  # asyncio's default high-water mark: a transport this full waits


class _WebSocketDriver(eio_aiohttp.WebSocket):
    """engine.io's aiohttp websocket without permessage-deflate, registered with its server
    (`websockets_open`) from the handshake until its handler returns.

    Compression is per connection (each keeps its own deflate state), so one frame's bytes could
    not go to every socket; the pushes are small JSON and JPEG, which gain little from it.
    `writer_sent` is when engine.io's writer task last wrote a packet: it closes the websocket
    when its queue stays empty for `ping_interval + ping_timeout`."""

    response: web.WebSocketResponse
    transport: asyncio.Transport
    writer_sent = 0.0

    async def __call__(self, environ: dict[str, Any]) -> web.WebSocketResponse:
        request = environ["aiohttp.request"]
        self._sock = self.response = web.WebSocketResponse(
            max_msg_size=self.server.max_http_buffer_size, compress=False
        )
        await self.response.prepare(request)
        self.environ = environ
        sock = getattr(self.handler, "__self__", None)  # the bound AsyncSocket._websocket_handler
        transport = request.transport
        opened = getattr(self.server, "websockets_open", None)
        if not isinstance(sock, eio_socket.AsyncSocket) or transport is None or opened is None:
            await self.handler(self)
            return self.response
        self.transport = transport
        self.writer_sent = time.monotonic()
        opened[sock.sid] = self
        try:
            await self.handler(self)
        finally:
            if opened.get(sock.sid) is self:
                del opened[sock.sid]
        return self.response

    async def send(self, message: str | bytes) -> None:
        self.writer_sent = time.monotonic()
        await super().send(message)


class _EngineServer(engineio.AsyncServer):
    """engine.io's server, knowing the websocket request of every session that upgraded, its
    open websockets (to write a shared frame to) and checking every client's pings each
    `sweep_s`."""

    sweep_s = 0.25

    def __init__(self, **kwargs: Any) -> None:
        """As engine.io's; `websockets` maps a session id to its upgrade request,
        `websockets_open` to its open websocket and that connection's transport."""
        super().__init__(**kwargs)
        drivers: dict[str, Any] = getattr(self, "_async")  # noqa: B009 (engine.io's async mode)
        self._async = {**drivers, "websocket": _WebSocketDriver}
        self.websockets: dict[str, web.Request] = {}
        self.websockets_open: dict[str, _WebSocketDriver] = {}
        self.writer_idle_s = (self.ping_interval + self.ping_timeout) / 2
        self.frames_written = 0  # text packets written straight to a websocket (`emit_now`)
        self.frames_queued = 0  # and those that took engine.io's queue instead

    def write_frame(self, eio_sid: str, frame: bytes) -> bool:
        """Write one websocket frame to the session's connection now, if its websocket is open
        and idle (see the module's docstring); False: nothing was written, queue the packet."""
        opened = self.websockets_open.get(eio_sid)
        sock = self.sockets.get(eio_sid)
        if opened is None or sock is None:
            return False
        transport = opened.transport
        if (
            sock.closed
            or sock.closing
            or sock.upgrading
            or not sock.upgraded
            or opened.response.closed
            or not sock.queue.empty()
            or not sock.queue._getters  # the writer is not waiting: it has packets in hand
            or transport.is_closing()
            or transport.get_write_buffer_size() > DIRECT_BUFFER_BYTES
            # a writer idle for half its timeout gets this one (pings come late under load)
            or time.monotonic() - opened.writer_sent > self.writer_idle_s
        ):
            return False
        transport.write(frame)
        return True

    async def handle_request(self, request: web.Request) -> web.StreamResponse:
        """engine.io's handler; an upgrade is recorded while its websocket is open."""
        sid = request.query.get("sid")
        if sid is None or request.query.get("transport") != "websocket":
            return await super().handle_request(request)
        self.websockets[sid] = request
        try:
            return await super().handle_request(request)
        finally:
            if self.websockets.get(sid) is request:
                del self.websockets[sid]

    async def _service_task(self) -> None:
        """engine.io's client check (closed sockets forgotten, a ping unanswered for
        `ping_timeout` closes its socket), for every client each `sweep_s` rather than each
        `ping_timeout`; ends when `shutdown()` sets `service_task_event`."""
        self.service_task_event = self.create_event()
        while not self.service_task_event.is_set():
            for sock in list(self.sockets.values()):
                if sock.closed:
                    self.sockets.pop(sock.sid, None)
                elif not sock.closing:
                    with contextlib.suppress(Exception):  # closed meanwhile: next sweep forgets it
                        await sock.check_ping_timeout()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self.service_task_event.wait(), self.sweep_s)


class CompatSocketServer(socketio.AsyncServer):
    """`socketio.AsyncServer` with its private hooks handed on under names of our own."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("serializer", CheckedPacket)
        super().__init__(**kwargs)

    async def _handle_eio_message(self, eio_sid: str, data: Any) -> None:
        await self.receive_packet(eio_sid, data)

    async def _handle_eio_disconnect(self, eio_sid: str, reason: Any) -> None:
        request = self.websocket_of(eio_sid)
        await super()._handle_eio_disconnect(eio_sid, reason)
        await self.client_gone(eio_sid, reason, request)

    def _engineio_server_class(self) -> type[engineio.AsyncServer]:
        return _EngineServer

    async def _handle_event_internal(
        self, server: Any, sid: str, eio_sid: str, data: Any, namespace: str, id: Any
    ) -> None:
        # python-socketio runs each event's handler in a task of its own, started here.
        if not self.event_starting(eio_sid):
            return
        try:
            await super()._handle_event_internal(server, sid, eio_sid, data, namespace, id)
        finally:
            self.event_done(eio_sid)

    def event_starting(self, eio_sid: str) -> bool:
        """An event of the client is about to be handled; False: drop it instead."""
        return True

    def event_done(self, eio_sid: str) -> None:
        """The handler of one event of the client returned."""

    async def receive_packet(self, eio_sid: str, data: Any) -> None:
        """A message (text packet or binary attachment) from a client: decode and dispatch it."""
        await self.dispatch_packet(eio_sid, data)

    async def dispatch_packet(self, eio_sid: str, data: Any) -> None:
        """python-socketio's decoding and dispatch of one message."""
        await super()._handle_eio_message(eio_sid, data)

    async def client_gone(self, eio_sid: str, reason: Any, request: web.Request | None) -> None:
        """After python-socketio forgot a client; `request`: what carried its websocket."""

    def websocket_of(self, eio_sid: str) -> web.Request | None:
        """The request whose connection carries the session's websocket: the upgrade of a
        polling session, or the first request of a websocket-only one (None for polling: its
        keep-alive connection may serve other requests)."""
        upgraded = self.eio.websockets.get(eio_sid)
        if upgraded is not None:
            return upgraded
        request = self.environ.get(eio_sid, {}).get("aiohttp.request")
        headers = getattr(request, "headers", None)
        if headers is not None and headers.get("Upgrade", "").lower() == "websocket":
            return request
        return None

    def handshake_requests(self) -> list[tuple[str, web.Request]]:
        """(engine.io sid, the request that opened the session) of every open session."""
        return [
            (eio_sid, request)
            for eio_sid, environ in list(self.environ.items())
            if isinstance(request := environ.get("aiohttp.request"), web.Request)
            and eio_sid in self.eio.sockets
        ]

    async def drop(self, eio_sid: str) -> None:
        """Disconnect a client from every namespace and cut its websocket's connection (engine.io
        forgets the client, but its websocket would wait for the peer's next frame)."""
        request = self.websocket_of(eio_sid)
        await self.eio.disconnect(eio_sid)
        abort(request)


def abort(request: Any) -> None:
    """Cut the TCP connection under `request`, if there is one."""
    transport = getattr(request, "transport", None)
    if transport is not None:
        transport.abort()


def backlog(sio: socketio.AsyncServer, sid: str, namespace: str) -> int:
    """Messages queued on the server for one client of `namespace` and not yet written to it."""
    eio_sid = sio.manager.eio_sid_from_sid(sid, namespace)
    sock = sio.eio.sockets.get(eio_sid) if eio_sid is not None else None
    return sock.queue.qsize() if sock is not None else 0


def is_open(sio: socketio.AsyncServer, eio_sid: str) -> bool:
    """Whether engine.io still has the session: its handlers run as tasks, so packets read before
    a client was dropped are still dispatched after it is gone."""
    return eio_sid in sio.eio.sockets


async def disconnect_all(sio: socketio.AsyncServer) -> None:
    """Disconnect every client of every namespace and close its engine.io socket at once."""
    sockets = list(sio.eio.sockets.values())
    for namespace in list(sio.manager.get_namespaces()):
        for sid, _ in list(sio.manager.get_participants(namespace, None)):
            await sio.disconnect(sid, namespace=namespace)
    for sock in sockets:
        await sock.close(wait=False)
        # engine.io's websocket writer only notices a closed socket when its queue yields None;
        # without this aiohttp would wait for every websocket until the ping timeout (45 s).
        sock.queue.put_nowait(None)
    await sio.shutdown()  # stops python-socketio's own background tasks


async def emit_now(
    sio: socketio.AsyncServer,
    event: str,
    data: Any,
    namespace: str,
    room: str | None = None,
    skip: Collection[str] = (),
) -> int:
    """`sio.emit(event, data, room=room, namespace=namespace)` (room: a room or one sid, None: all
    clients) except the sids in `skip`: encoded once, queued on every socket before returning, and
    no await that lets other work run between two clients. Returns the clients it queued for."""
    recipients = [e for sid, e in sio.manager.get_participants(namespace, room) if sid not in skip]
    if not recipients:
        return 0  # nobody to encode it for (a console nobody has open)
    args = list(data) if isinstance(data, tuple) else [] if data is None else [data]
    pkt = sio.packet_class(sio_packet.EVENT, namespace=namespace, data=[event, *args])
    encoded = pkt.encode()
    if isinstance(encoded, str) and isinstance(sio.eio, _EngineServer):
        await _emit_text(sio.eio, eio_packet.Packet(eio_packet.MESSAGE, encoded), recipients)
        return len(recipients)
    packets = [
        eio_packet.Packet(eio_packet.MESSAGE, part)
        for part in (encoded if isinstance(encoded, list) else [encoded])
    ]
    for eio_sid in recipients:
        for part in packets:
            await sio.eio.send_packet(eio_sid, part)
    return len(recipients)


async def _emit_text(eio: _EngineServer, pkt: eio_packet.Packet, recipients: list[str]) -> None:
    """One text packet to every recipient: framed once and written to each idle websocket,
    queued (engine.io's path) for the others."""
    frame = websocket_text_frame(pkt.encode())
    written = queued = 0
    for eio_sid in recipients:
        if eio.write_frame(eio_sid, frame):
            written += 1
        elif eio_sid in eio.sockets:  # not one engine.io closed while python-socketio still has it
            await eio.send_packet(eio_sid, pkt)
            queued += 1
    eio.frames_written += written
    eio.frames_queued += queued


def websocket_text_frame(text: str) -> bytes:
    """A final, unmasked websocket text frame (RFC 6455 5.2) as a server sends it."""
    data = text.encode()
    size = len(data)
    if size < 126:
        header = struct.pack("!BB", 0x81, size)
    elif size < 65536:
        header = struct.pack("!BBH", 0x81, 126, size)
    else:
        header = struct.pack("!BBQ", 0x81, 127, size)
    return header + data


async def emit_acked(
    sio: socketio.AsyncServer,
    event: str,
    data: tuple[Any, ...],
    sid: str,
    namespace: str,
    callback: Callable[..., Any],
) -> bool:
    """`sio.emit(event, data, to=sid, namespace=namespace, callback=callback)` without the task
    and wait python-socketio puts around it; False when `sid` is not connected to `namespace`."""
    eio_sid = sio.manager.eio_sid_from_sid(sid, namespace)
    if eio_sid is None or eio_sid not in sio.eio.sockets:
        return False
    ack = sio.manager._generate_ack_id(sid, callback)
    pkt = sio.packet_class(sio_packet.EVENT, namespace=namespace, data=[event, *data], id=ack)
    await sio._send_packet(eio_sid, pkt)
    return True


class EmitOnceRedisManager(socketio.AsyncRedisManager):
    """python-socketio's Redis manager whose messages from other processes reach this process's
    clients through `emit_now`; `accept(message)` says which it delivers at all (one without a
    callback only: an acknowledgement across processes is not something a broadcast needs)."""

    def __init__(self, url: str, channel: str, accept: Callable[[dict[str, Any]], bool]) -> None:
        super().__init__(url, channel=channel)
        self._accept = accept

    async def _handle_emit(self, message: dict[str, Any]) -> None:
        if not isinstance(message, dict) or not self._accept(message) or message.get("callback"):
            return
        event, data, namespace = message.get("event"), message.get("data"), message.get("namespace")
        room = message.get("room")
        if (
            not isinstance(event, str)
            or not isinstance(data, list)
            or not isinstance(namespace, str)
        ):
            return
        if room is not None and not isinstance(room, str):
            return
        await emit_now(self.server, event, tuple(data), namespace, room)
