"""The python-engineio internals the server relies on, in one place.

python-socketio has no public call for "how far behind is this client" or "close every connection
now", so these read `AsyncServer.eio.sockets` (engine.io sid -> socket) and each socket's `queue`
(the unbounded asyncio.Queue its writer task drains). tests/test_engineio_compat.py checks them
against the installed python-socketio/python-engineio on a real server.
"""

from __future__ import annotations

import socketio


def backlog(sio: socketio.AsyncServer, sid: str, namespace: str) -> int:
    """Messages queued on the server for one client of `namespace` and not yet written to it."""
    eio_sid = sio.manager.eio_sid_from_sid(sid, namespace)
    sock = sio.eio.sockets.get(eio_sid) if eio_sid is not None else None
    return sock.queue.qsize() if sock is not None else 0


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
