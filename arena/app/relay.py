"""The video relay as one cleanup context: robot cameras to their viewers, stamped from the track
(FRAME_POSES, POSES)."""

from __future__ import annotations

from collections.abc import AsyncIterator

from aiohttp import web

from arena.app.keys import BUS, CONFIG, RELAY, SIO
from arena.app.services import Service
from arena.bus import FRAME_POSES, POSES, ROBOT_FRAMES
from arena.hub.relay import VideoRelay


async def relay_context(app: web.Application) -> AsyncIterator[None]:
    """Subscribed to the tracked poses before anyone can watch; every pull stopped at the end."""
    config, bus = app[CONFIG], app[BUS]
    recording = config.recording
    on_frame = (
        (lambda frame: bus.publish(ROBOT_FRAMES, frame))
        if recording is not None and recording.camera_fps > 0
        else None
    )
    relay = app[RELAY] = VideoRelay(app[SIO], config.robots, on_frame=on_frame)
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
