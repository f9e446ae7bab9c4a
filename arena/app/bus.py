"""The one emitter to browsers (with `/state`'s broadcaster of the bus) as one cleanup context."""

from __future__ import annotations

from collections.abc import AsyncIterator

from aiohttp import web

from arena.app.keys import BUS, EMITTER, SIO, STATE
from arena.app.services import Service
from arena.bus import CAMERA_POSES, CAMERA_STATS, LINK_STATE, POSES
from arena.hub.broadcaster import Broadcaster, StateNamespace
from arena.hub.emitter import Emitter
from arena.hub.spectators import ArenaRedisManager

BROADCAST_TOPICS = (POSES, CAMERA_POSES, CAMERA_STATS, LINK_STATE)


async def bus_context(app: web.Application) -> AsyncIterator[None]:
    """The bus's topics (build_app made it) pushed to `/state`; the emitter every later context's
    pushes leave from (it stops last)."""
    bus = app[BUS]
    manager = app[SIO].manager
    forward = manager.forward if isinstance(manager, ArenaRedisManager) else None
    emitter = app[EMITTER] = Emitter(app[SIO], forward)
    broadcaster = Broadcaster(bus, emitter)
    for topic in BROADCAST_TOPICS:
        broadcaster.add_topic(topic)
    app[STATE] = StateNamespace(broadcaster)
    emitter.add(broadcaster)
    await emitter.start()
    yield
    await emitter.stop()


BUS_PUSH = Service("bus", bus_context, needs=(BUS, SIO), provides=(EMITTER, STATE))
