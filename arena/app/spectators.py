"""With `[hub] redis_url`: the arena's refresh of the spectators' caches, as a cleanup context."""

from __future__ import annotations

from collections.abc import AsyncIterator

from aiohttp import web

from arena.app.bus import BROADCAST_TOPICS
from arena.app.keys import BUS, KIOSK_BOARDS, SIO
from arena.app.services import Service
from arena.hub.broadcaster import state_snapshot
from arena.hub.spectators import ArenaRedisManager, refresh_spectators
from arena.tasks import start_task, stop_tasks


async def spectators_context(app: web.Application) -> AsyncIterator[None]:
    """Publish the whole state for `arena spectate` every few seconds while the app runs."""
    sio = app[SIO]
    manager = sio.manager
    if not isinstance(manager, ArenaRedisManager):
        yield
        return
    bus = app[BUS]
    task = start_task(
        refresh_spectators(
            sio, manager, lambda: state_snapshot(bus, BROADCAST_TOPICS), app.get(KIOSK_BOARDS)
        ),
        "spectators-refresh",
    )
    try:
        yield
    finally:
        await stop_tasks(task)
        await manager.close()


SPECTATORS = Service("spectators", spectators_context, needs=(SIO, BUS))
