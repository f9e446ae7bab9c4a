"""The python-socketio/python-engineio internals the server relies on, in one place.

python-socketio has no public call for "how far behind is this client" or "close every connection
now", so these read `AsyncServer.eio.sockets` (engine.io sid -> socket) and each socket's `queue`
(the unbounded asyncio.Queue its writer task drains). Its `emit` makes one task per recipient and
waits for all of them, so a send to one client yields to the loop and the next client waits
behind whatever runs meanwhile; `emit_now` and `emit_acked` queue the packets on each socket
directly, encoded once, without yielding (the queue is unbounded; only a socket that timed out
its pings is closed on the way). tests/test_engineio_compat.py checks them against the installed
python-socketio/python-engineio on a real server.
"""

from __future__ import annotations

from collections.abc import Callable, Collection
from typing import Any

import socketio
from engineio import packet as eio_packet
from socketio import packet as sio_packet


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
    packets = [
        eio_packet.Packet(eio_packet.MESSAGE, part)
        for part in (encoded if isinstance(encoded, list) else [encoded])
    ]
    for eio_sid in recipients:
        for part in packets:
            await sio.eio.send_packet(eio_sid, part)
    return len(recipients)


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
