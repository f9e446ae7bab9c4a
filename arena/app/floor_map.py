"""The floor-marker map as a cleanup context: loaded (or made) once the cameras run."""

from __future__ import annotations

from collections.abc import AsyncIterator

from aiohttp import web

from arena.app.keys import CAMERAS, CONFIG, FLOOR_MAPPER
from arena.app.services import Service
from arena.vision.mapping import FloorMapper
from arena.vision.processor import FrameProcessor


async def floor_map_context(app: web.Application) -> AsyncIterator[None]:
    """Hand the saved map to the cameras, or map the floor; a running mapping stops first."""
    cameras = app[CAMERAS]

    def processors() -> dict[str, FrameProcessor]:
        return {n: t.processor for n, t in cameras.items() if t.processor is not None}

    mapper = app[FLOOR_MAPPER] = FloorMapper(app[CONFIG], processors)
    await mapper.start()
    try:
        yield
    finally:
        await mapper.stop()


FLOOR_MAP_SERVICE = Service(
    "floor map", floor_map_context, needs=(CONFIG, CAMERAS), provides=(FLOOR_MAPPER,)
)
