"""The floor-marker map for the operator: what it is, and mapping the floor again."""

from __future__ import annotations

from collections.abc import Callable

from aiohttp import web

from arena.access.auth import OperatorAuth
from arena.jsonapi import json_error
from arena.vision.floor_map import FloorMapError
from arena.vision.mapping import FloorMapper, MappingBusy


class FloorMapRoutes:
    """`mapper()` is the floor map's context's mapper once it has started (None before)."""

    def __init__(self, mapper: Callable[[], FloorMapper | None], auth: OperatorAuth) -> None:
        self._mapper = mapper
        self._auth = auth

    async def _require(self, request: web.Request) -> FloorMapper:
        await self._auth.require(request)
        mapper = self._mapper()
        if mapper is None:
            raise json_error(web.HTTPServiceUnavailable, "the cameras are not running")
        return mapper

    async def show(self, request: web.Request) -> web.Response:
        """The map (markers, residual, time), whether one is being made, the last error."""
        mapper = await self._require(request)
        return web.json_response({"enabled": mapper.enabled, **mapper.state().to_json()})

    async def remap(self, request: web.Request) -> web.Response:
        """Map the floor again from the cameras' next frames (202; 409 while one runs)."""
        mapper = await self._require(request)
        try:
            mapper.request()
        except (MappingBusy, FloorMapError) as err:
            raise json_error(web.HTTPConflict, str(err)) from None
        return web.json_response({"mapping": True}, status=202)


def setup_floor_map(app: web.Application, routes: FloorMapRoutes) -> None:
    """Register the floor map's routes."""
    app.router.add_get("/api/operator/floor-map", routes.show)
    app.router.add_post("/api/operator/floor-map", routes.remap)
