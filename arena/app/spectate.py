"""`arena spectate`'s server: the pages and the read-only `/state` and `/kiosk`, fed from Redis.

No cameras, robots, game loop or database. python-socketio's Redis manager delivers the arena's
public broadcasts to this process's browsers (`EmitOnceRedisManager`: each encoded once and queued
on every socket at once); `follow_arena` keeps the cache that a browser gets as its first
snapshot.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Any

from aiohttp import web

from arena.app.keys import CONFIG, SIO
from arena.app.memory import MEMORY
from arena.app.namespaces import namespaces_service
from arena.config import ArenaConfig
from arena.http.errors import json_errors
from arena.http.guard import body_deadline, host_check, same_origin_writes
from arena.http.static import setup_static
from arena.hub.engine import ArenaSocketServer
from arena.hub.engineio_compat import EmitOnceRedisManager, disconnect_all
from arena.hub.spectators import (
    CHANNEL,
    SpectatorCache,
    SpectatorKiosk,
    SpectatorState,
    follow_arena,
    is_public,
)
from arena.tasks import start_task, stop_tasks

CACHE = web.AppKey("spectator_cache", SpectatorCache)
SPECTATOR_STATE = web.AppKey("spectator_state", SpectatorState)  # /state
SPECTATOR_KIOSK = web.AppKey("spectator_kiosk", SpectatorKiosk)  # /kiosk


async def _follow_context(app: web.Application) -> AsyncIterator[None]:
    url = app[CONFIG].hub.redis_url
    assert url is not None
    sio = app[SIO]

    async def boards_changed(scores: Any) -> None:
        await sio.emit("scores", scores, namespace="/kiosk", ignore_queue=True)

    task = start_task(follow_arena(url, app[CACHE], boards_changed), "follow-arena")
    try:
        yield
    finally:
        await stop_tasks(task)


async def _health(request: web.Request) -> web.Response:
    cache = request.app[CACHE]
    eio = request.app[SIO].eio
    return web.json_response({
        "status": "ok", "role": "spectate", "messages": cache.messages,
        # the arena's pushes as websocket frames written at once, and those queued per socket
        "frames_written": getattr(eio, "frames_written", 0),
        "frames_queued": getattr(eio, "frames_queued", 0),
    })  # fmt: skip


def build_spectate_app(config: ArenaConfig) -> web.Application:
    """The spectator server for the arena `config` describes (its `[hub] redis_url`)."""
    url = config.hub.redis_url
    if not url:
        raise ValueError("arena spectate needs [hub] redis_url")
    app = web.Application(
        client_max_size=64 * 1024,
        middlewares=[
            host_check(config.server.allowed_hosts),
            same_origin_writes,
            body_deadline,
            json_errors,
        ],
    )
    app[CONFIG] = config
    cache = app[CACHE] = SpectatorCache()
    sio = app[SIO] = ArenaSocketServer(
        config.hub.silent_client_s,
        client_manager=EmitOnceRedisManager(url, channel=CHANNEL, accept=is_public),
    )
    sio.attach(app)
    app[SPECTATOR_STATE] = SpectatorState(cache)
    app[SPECTATOR_KIOSK] = SpectatorKiosk(cache)
    app.on_shutdown.append(lambda app: disconnect_all(app[SIO]))
    app.cleanup_ctx.extend(
        [
            namespaces_service(SPECTATOR_STATE, SPECTATOR_KIOSK).context,
            _follow_context,
            MEMORY.context,  # last, as in arena serve: start-up out of the collector's full passes
        ]
    )
    app.router.add_get("/health", _health)
    setup_static(app)
    return app
