"""REST views of live state: cameras (with world-frame refresh) and robots (poses and links)."""

from __future__ import annotations

import asyncio
from typing import TYPE_CHECKING

from aiohttp import web

from arena.bus import CAMERA_STATS, LINK_STATE, POSES
from arena.jsonapi import json_error
from arena.keys import BUS, CAMERAS, CONFIG, MISSION, OPERATOR
from arena.model.jsonable import to_jsonable
from arena.model.mission import LocalEstimate

if TYPE_CHECKING:
    from arena.vision.pipeline import CameraTask


async def cameras(request: web.Request) -> web.Response:
    """Per-camera statistics: fps, decode/detect ms, dropped frames, markers, origin lock."""
    stats = request.app[BUS].latest(CAMERA_STATS)
    names = [c.name for c in request.app[CONFIG].cameras]
    return web.json_response(
        {"cameras": [{"name": n, "stats": to_jsonable(stats.get(n))} for n in names]}
    )


async def _operator_camera(request: web.Request) -> tuple[str, CameraTask]:
    """The camera the path names, for the operator only (403), and only one there is (404)."""
    await request.app[OPERATOR].require(request)
    name = request.match_info["name"]
    task = request.app.get(CAMERAS, {}).get(name)
    if task is None:
        raise json_error(web.HTTPNotFound, f"no camera named {name[:64]!r}")
    return name, task


async def refresh_world(request: web.Request) -> web.Response:
    """Re-estimate a camera's world frame from its next good frames (the seed's 'r' key)."""
    name, task = await _operator_camera(request)
    task.refresh_world()
    return web.json_response({"camera": name, "refreshing": True}, status=202)


async def camera_preview(request: web.Request) -> web.Response:
    """Operator only: the camera's newest frame with the detected markers drawn (JPEG)."""
    name, task = await _operator_camera(request)
    processor = task.processor
    jpeg = None if processor is None else await asyncio.to_thread(task.preview.jpeg, processor)
    if jpeg is None:
        raise json_error(web.HTTPServiceUnavailable, f"camera {name[:64]!r} has no frame yet")
    return web.Response(body=jpeg, content_type="image/jpeg", headers={"Cache-Control": "no-store"})


def _local(estimate: LocalEstimate | None) -> dict[str, float] | None:
    """A robot's own reported pose (`PUT /agentsLocal/<id>`) for the operator, or None."""
    if estimate is None:
        return None
    return {"x": estimate.x, "y": estimate.y, "theta": estimate.theta, "t": estimate.t}


async def robots(request: web.Request) -> web.Response:
    """Every configured robot with its latest tracked pose, link state and own estimate."""
    bus = request.app[BUS]
    poses, links = bus.latest(POSES), bus.latest(LINK_STATE)
    mission = request.app.get(MISSION)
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
                for r in request.app[CONFIG].robots
            ]
        }
    )


def setup_state(app: web.Application) -> None:
    """Register the state routes."""
    app.router.add_get("/api/cameras", cameras)
    app.router.add_post("/api/cameras/{name}/refresh", refresh_world)
    app.router.add_get("/api/operator/cameras/{name}/preview.jpg", camera_preview)
    app.router.add_get("/api/robots", robots)
