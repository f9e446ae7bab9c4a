"""The video relay as one cleanup context: robot cameras to their viewers, stamped from POSES."""

from __future__ import annotations

from collections.abc import AsyncIterator

from aiohttp import web

from arena.app.services import Service
from arena.bus import POSES
from arena.hub.relay import VideoRelay
from arena.keys import BUS, CONFIG, RELAY, SIO


async def relay_context(app: web.Application) -> AsyncIterator[None]:
    """Subscribed to the tracked poses before anyone can watch; every pull stopped at the end."""
    relay = app[RELAY] = VideoRelay(app[SIO], app[CONFIG].robots)
    unsubscribe = app[BUS].subscribe(POSES, relay.add_pose)
    try:
        yield
    finally:
        unsubscribe()
        await relay.stop()


RELAY_SERVICE = Service("relay", relay_context, needs=(CONFIG, BUS, SIO), provides=(RELAY,))
