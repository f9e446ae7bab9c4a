"""The composition root: `build_app` makes the whole server, one cleanup context per service.

The contexts start in the order listed (each may use what the ones before it set) and stop in
reverse. Every key they set is in `arena/keys.py`.
"""

from __future__ import annotations

import time

import socketio
from aiohttp import web

from arena.app.bus import bus_context
from arena.app.cameras import cameras_context
from arena.app.robots import robots_context
from arena.app.store import store_context
from arena.config import ArenaConfig
from arena.http.errors import json_errors
from arena.http.health import setup_health
from arena.http.micro import setup_micro_api
from arena.http.scores import setup_scores
from arena.http.state import setup_state
from arena.http.static import setup_static
from arena.keys import CONFIG, SIO, STARTED_AT


def build_app(config: ArenaConfig, database_url: str | None = None) -> web.Application:
    """The whole server for `config`; services start and stop with the app's cleanup contexts."""
    app = web.Application(client_max_size=1024 * 1024, middlewares=[json_errors])
    app[CONFIG] = config
    app[STARTED_AT] = time.monotonic()
    # The default origin check (same origin only) stays on: `[]` would switch it off and let any
    # web page a visitor has open drive the robots over a cross-site websocket.
    app[SIO] = socketio.AsyncServer(async_mode="aiohttp", logger=False)
    app[SIO].attach(app)
    app.on_shutdown.append(_disconnect_browsers)

    app.cleanup_ctx.extend(
        [
            store_context(database_url),
            bus_context,
            cameras_context,
            robots_context,
        ]
    )
    for setup_routes in (setup_micro_api, setup_health, setup_scores, setup_state, setup_static):
        setup_routes(app)
    return app


async def _disconnect_browsers(app: web.Application) -> None:
    """Close every Socket.IO connection first, so shutdown never waits on an open websocket."""
    sio = app[SIO]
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
