"""REST views of live state: cameras (with world-frame refresh) and robots (poses and links)."""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

from aiohttp import web

from arena.access.auth import OperatorAuth
from arena.bus import CAMERA_STATS, LINK_STATE, POSES, Bus
from arena.config import ArenaConfig
from arena.jsonapi import json_error
from arena.model.jsonable import to_jsonable
from arena.model.mission import LocalEstimate, Mission

if TYPE_CHECKING:
    from arena.vision.pipeline import CameraTask


def _local(estimate: LocalEstimate | None) -> dict[str, float] | None:
    """A robot's own reported pose (`PUT /agentsLocal/<id>`) for the operator, or None."""
    if estimate is None:
        return None
    return {"x": estimate.x, "y": estimate.y, "theta": estimate.theta, "t": estimate.t}


class StateRoutes:
    """The live state's handlers over the bus, the config, the cameras, the mission and the
    operator session; `cameras()` is the cameras' context's tasks once it has started."""

    def __init__(
        self,
        config: ArenaConfig,
        bus: Bus,
        cameras: Callable[[], Mapping[str, CameraTask]],
        mission: Mission | None,
        auth: OperatorAuth,
    ) -> None:
        self._config = config
        self._bus = bus
        self._cameras = cameras
        self._mission = mission
        self._auth = auth

    async def cameras(self, request: web.Request) -> web.Response:
        """Per-camera statistics: fps, decode/detect ms, dropped frames, markers, origin lock."""
        stats = self._bus.latest(CAMERA_STATS)
        names = [c.name for c in self._config.cameras]
        return web.json_response(
            {"cameras": [{"name": n, "stats": to_jsonable(stats.get(n))} for n in names]}
        )

    async def _operator_camera(self, request: web.Request) -> tuple[str, CameraTask]:
        """The camera the path names, for the operator only (403), and only one there is (404)."""
        await self._auth.require(request)
        name = request.match_info["name"]
        task = self._cameras().get(name)
        if task is None:
            raise json_error(web.HTTPNotFound, f"no camera named {name[:64]!r}")
        return name, task

    async def refresh_world(self, request: web.Request) -> web.Response:
        """Re-estimate a camera's world frame from its next good frames (the seed's 'r' key)."""
        name, task = await self._operator_camera(request)
        task.refresh_world()
        return web.json_response({"camera": name, "refreshing": True}, status=202)

    async def camera_preview(self, request: web.Request) -> web.Response:
        """Operator only: the camera's newest frame with the detected markers drawn (JPEG)."""
        name, task = await self._operator_camera(request)
        processor = task.processor
        jpeg = None if processor is None else await asyncio.to_thread(task.preview.jpeg, processor)
        if jpeg is None:
            raise json_error(web.HTTPServiceUnavailable, f"camera {name[:64]!r} has no frame yet")
        return web.Response(
            body=jpeg, content_type="image/jpeg", headers={"Cache-Control": "no-store"}
        )

    async def robots(self, request: web.Request) -> web.Response:
        """Every configured robot with its latest tracked pose, link state and own estimate."""
        bus = self._bus
        poses, links = bus.latest(POSES), bus.latest(LINK_STATE)
        mission = self._mission
        return web.json_response(
            {
                "robots": [
                    {
                        "name": r.name,
                        "marker_id": r.marker_id,
                        "pose": to_jsonable(poses.get(r.name)),
                        "link": to_jsonable(links.get(r.name)),
                        "local": _local(mission.local(r.agent_id) if mission else None),
                    }
                    for r in self._config.robots
                ]
            }
        )


def setup_state(app: web.Application, routes: StateRoutes) -> None:
    """Register the state routes."""
    app.router.add_get("/api/cameras", routes.cameras)
    app.router.add_post("/api/cameras/{name}/refresh", routes.refresh_world)
    app.router.add_get("/api/operator/cameras/{name}/preview.jpg", routes.camera_preview)
    app.router.add_get("/api/robots", routes.robots)
