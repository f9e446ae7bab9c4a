"""With `[hub] redis_url`: the arena's refresh of the spectators' caches, as a cleanup context."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator

from aiohttp import web

from arena.app.bus import BROADCAST_TOPICS
from arena.hub.broadcaster import state_snapshot
from arena.hub.spectators import ArenaRedisManager, refresh_spectators
from arena.keys import BUS, KIOSK_BOARDS, SIO


async def spectators_context(app: web.Application) -> AsyncIterator[None]:
    """Publish the whole state for `arena spectate` every few seconds while the app runs."""
    sio = app[SIO]
    manager = sio.manager
    if not isinstance(manager, ArenaRedisManager):
        yield
        return
    bus = app[BUS]
    task = asyncio.create_task(
        refresh_spectators(
            sio, manager, lambda: state_snapshot(bus, BROADCAST_TOPICS), app.get(KIOSK_BOARDS)
        ),
        name="spectators-refresh",
    )
    try:
        yield
    finally:
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        await manager.close()
