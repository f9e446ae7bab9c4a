"""Composition root: builds the aiohttp application, one cleanup context per service."""

from __future__ import annotations

import logging
import time
from collections.abc import AsyncIterator

import socketio
from aiohttp import web

from arena.bus import CAMERA_POSES, CAMERA_STATS, LINK_STATE, POSES, Bus
from arena.config import ArenaConfig
from arena.http.errors import json_errors
from arena.http.health import setup_health
from arena.http.micro import setup_micro_api
from arena.http.scores import setup_scores
from arena.http.state import setup_state
from arena.http.static import setup_static
from arena.hub.broadcaster import Broadcaster
from arena.keys import BUS, CONFIG, SIO, STARTED_AT, STORE
from arena.services.cameras import setup_cameras
from arena.services.robots import setup_robots

_LOGGER = logging.getLogger(__name__)


def build_app(config: ArenaConfig, database_url: str | None = None) -> web.Application:
    """The whole server for `config`; services start and stop with the app's cleanup contexts."""
    app = web.Application(client_max_size=1024 * 1024, middlewares=[json_errors])
    app[CONFIG] = config
    app[BUS] = Bus()
    app[STARTED_AT] = time.monotonic()
    # The default origin check (same origin only) stays on: `[]` would switch it off and let any
    # web page a visitor has open drive the robots over a cross-site websocket.
    sio = socketio.AsyncServer(async_mode="aiohttp", logger=False)
    sio.attach(app)
    app[SIO] = sio

    app.cleanup_ctx.append(_store_context(database_url))
    app.cleanup_ctx.append(_broadcaster_context)
    app.on_shutdown.append(_disconnect_browsers)

    setup_cameras(app)  # camera tasks and the tracker
    setup_robots(app)  # robot gateway, UDP poses, Socket.IO /control
    setup_micro_api(app)
    setup_health(app)
    setup_scores(app)
    setup_state(app)
    setup_static(app)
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


async def _broadcaster_context(app: web.Application) -> AsyncIterator[None]:
    """The one broadcaster of bus state to browsers (Socket.IO `/state`)."""
    broadcaster = Broadcaster(app[BUS], app[SIO])
    for topic in (POSES, CAMERA_POSES, CAMERA_STATS, LINK_STATE):
        broadcaster.add_topic(topic)
    await broadcaster.start()
    yield
    await broadcaster.stop()


def _store_context(database_url: str | None):
    """Cleanup context of the score store (embedded PostgreSQL unless a URL is given)."""

    async def store_context(app: web.Application) -> AsyncIterator[None]:
        """Open the score store for the app's lifetime and close it on shutdown."""
        from arena.store import Store

        config = app[CONFIG]
        store = await Store.open(database_url, config.server.data_dir)
        app[STORE] = store
        _LOGGER.info("score store open (database %s)", await store.database_status())
        yield
        await store.close()

    return store_context
