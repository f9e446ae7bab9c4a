"""Ended operator sessions close their Socket.IO connections (arena.hub.sessions)."""

from __future__ import annotations

from collections.abc import AsyncIterator

from aiohttp import web

from arena.app.keys import OPERATOR, SIO
from arena.app.services import Service
from arena.hub.engineio_compat import CompatSocketServer
from arena.hub.sessions import SessionSockets


async def session_sockets_context(app: web.Application) -> AsyncIterator[None]:
    """Subscribed to OPERATOR's ended sessions while the app runs."""
    sio = app[SIO]
    assert isinstance(sio, CompatSocketServer), "the app's Socket.IO server is ArenaSocketServer"
    closer = SessionSockets(sio)
    unsubscribe = app[OPERATOR].subscribe_ended(closer.session_ended)
    try:
        yield
    finally:
        unsubscribe()
        await closer.stop()


SESSION_SOCKETS = Service("session sockets", session_sockets_context, needs=(SIO, OPERATOR))
