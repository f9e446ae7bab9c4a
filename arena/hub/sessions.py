"""An operator session that ends (logout, a new login from the same browser, its time up) takes
its Socket.IO connections with it, on every namespace: the console stops getting pushes and its
robot videos at once, instead of only having its actions refused."""

from __future__ import annotations

import asyncio
import logging

from arena.access.callers import session_tokens
from arena.hub.engineio_compat import CompatSocketServer
from arena.tasks import stop_tasks

_LOGGER = logging.getLogger(__name__)


async def close_session_sockets(sio: CompatSocketServer, token: str) -> int:
    """Drop every connection whose handshake carried the operator session `token`; how many."""
    dropped = 0
    for eio_sid, request in sio.handshake_requests():
        if (await session_tokens(request)).operator_token == token:
            await sio.drop(eio_sid)
            dropped += 1
    return dropped


class SessionSockets:
    """Closes the connections of each ended session in a task of its own, held until done."""

    def __init__(self, sio: CompatSocketServer) -> None:
        self._sio = sio
        self._tasks: set[asyncio.Task[int]] = set()

    def session_ended(self, token: str) -> None:
        """An operator session ended (OperatorAuth.subscribe_ended): close its connections."""
        task = asyncio.get_running_loop().create_task(
            close_session_sockets(self._sio, token), name="close session sockets"
        )
        self._tasks.add(task)
        task.add_done_callback(self._done)

    def _done(self, task: asyncio.Task[int]) -> None:
        """Forget a finished task; say what it did (or why it failed)."""
        self._tasks.discard(task)
        if task.cancelled():
            return
        if (err := task.exception()) is not None:
            _LOGGER.error("closing an ended session's sockets failed: %r", err)
        elif task.result():
            _LOGGER.info("operator session ended: %d connections closed", task.result())

    async def stop(self) -> None:
        """Cancel and await what is still closing."""
        await stop_tasks(*self._tasks)
