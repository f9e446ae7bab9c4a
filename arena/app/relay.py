"""The video relay as one cleanup context: robot cameras to their viewers, stamped from the track
(FRAME_POSES, POSES)."""

from __future__ import annotations

from collections.abc import AsyncIterator

from aiohttp import web

from arena.app.services import Service
from arena.bus import FRAME_POSES, POSES
from arena.hub.relay import VideoRelay
from arena.keys import BUS, CONFIG, RELAY, SIO


async def relay_context(app: web.Application) -> AsyncIterator[None]:
    """Subscribed to the tracked poses before anyone can watch; every pull stopped at the end."""
    relay = app[RELAY] = VideoRelay(app[SIO], app[CONFIG].robots)
    bus = app[BUS]
    unsubscribes = [
        bus.subscribe(POSES, relay.add_pose),
        bus.subscribe(FRAME_POSES, relay.add_frame_pose),
    ]
    try:
        yield
    finally:
        for unsubscribe in unsubscribes:
            unsubscribe()
        await relay.stop()


RELAY_SERVICE = Service("relay", relay_context, needs=(CONFIG, BUS, SIO), provides=(RELAY,))
