"""Every Socket.IO namespace of a server, registered in one place.

The context that owns a namespace makes it (with the services it fronts) and sets it under its key;
`namespaces_service` registers the ones a server serves once they are all made. The cleanup
contexts run before the server accepts a connection, so no client ever meets a namespace that is
not there yet. `arena serve`, `arena replay` and `arena spectate` each list theirs here.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Any

import socketio
from aiohttp import web

from arena.app.keys import SIO
from arena.app.services import Service


def namespaces_service(*keys: web.AppKey[Any]) -> Service:
    """The context that registers the namespace under each of `keys` (each one a need)."""

    async def namespaces_context(app: web.Application) -> AsyncIterator[None]:
        sio = app[SIO]
        for key in keys:
            namespace = app[key]
            assert isinstance(namespace, socketio.AsyncNamespace), key
            sio.register_namespace(namespace)
        yield

    return Service("namespaces", namespaces_context, needs=(SIO, *keys))
