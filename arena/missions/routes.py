"""REST routes of missions and drawings: progress for everyone; upload, start, pause, resume, abort
and drawing for the signed-in operator only."""

from __future__ import annotations

import re
from collections.abc import Awaitable, Callable
from typing import Any

from aiohttp import web

from arena.jsonapi import json_error, read_body, read_json_object
from arena.keys import MISSIONS, OPERATOR
from arena.missions.files import MAX_FILE_BYTES, MissionFileError
from arena.missions.runner import RunError
from arena.missions.service import MissionService, strokes_from_json

MAX_DRAWING_BYTES = 1024 * 1024
_RUN_NAME = re.compile(r"^[0-9]{8}-[0-9]{6}-(mission|drawing)$")
_FILE_NAME = re.compile(r"^[\w .-]{1,100}\.(csv|json|xlsx)$", re.IGNORECASE)

Handler = Callable[[web.Request], Awaitable[web.StreamResponse]]


def _service(request: web.Request) -> MissionService:
    """The missions service of the app."""
    return request.app[MISSIONS]


async def get_progress(request: web.Request) -> web.Response:
    """`GET /api/missions`: the run, the loaded mission's agents and the last finished run."""
    return web.json_response(_service(request).progress())


async def post_mission(request: web.Request) -> web.Response:
    """`POST /api/missions?name=goals.csv` with the file as the body (operator)."""
    await request.app[OPERATOR].require(request)
    name = request.query.get("name", "")
    if not _FILE_NAME.match(name):
        raise json_error(web.HTTPBadRequest, "name must be a file name ending .csv, .json or .xlsx")
    data = await read_body(request, MAX_FILE_BYTES)
    try:
        plan = _service(request).load_bytes(name, data)
    except MissionFileError as err:
        raise json_error(web.HTTPBadRequest, str(err)) from None
    except RunError as err:
        raise json_error(web.HTTPConflict, str(err)) from None
    agents = {str(agent): len(points) for agent, points in sorted(plan.paths.items())}
    return web.json_response({"loaded": plan.source, "timed": plan.timed, "points": agents})


def _operator_action(action: Callable[[MissionService], Any]) -> Handler:
    """A POST route that runs `action` on the service for the operator (409 when refused)."""

    async def handler(request: web.Request) -> web.Response:
        """Check the session, act, answer with the progress."""
        await request.app[OPERATOR].require(request)
        try:
            action(_service(request))
        except RunError as err:
            raise json_error(web.HTTPConflict, str(err)) from None
        return web.json_response(_service(request).progress())

    return handler


async def post_drawing(request: web.Request) -> web.Response:
    """`POST /api/drawings` `{"strokes": [[[x, y], ...], ...], "robots": [names]?}` (operator):
    the strokes clipped to the paper, shared out and drawn."""
    await request.app[OPERATOR].require(request)
    body = await read_json_object(request, MAX_DRAWING_BYTES)
    robots = body.get("robots")
    if robots is not None and not (
        isinstance(robots, list) and robots and all(isinstance(r, str) for r in robots)
    ):
        raise json_error(web.HTTPBadRequest, "robots must be a list of robot names")
    try:
        strokes = strokes_from_json(body.get("strokes"))
        program, outside = _service(request).start_drawing(strokes, robots)
    except ValueError as err:  # RunError is a ValueError too
        status = web.HTTPConflict if isinstance(err, RunError) else web.HTTPBadRequest
        raise json_error(status, str(err)) from None
    return web.json_response(
        {
            "clipped": [[list(p) for p in stroke] for stroke in program.strokes],
            "outside_points": outside,
            "robots": {p.robot: sum(j.pen_down for j in p.jobs) for p in program.robots},
        }
    )


async def get_draw_setup(request: web.Request) -> web.Response:
    """`GET /api/draw`: what the drawing page needs: paper, area, robots seen, operator or not."""
    service = _service(request)
    missions = service.config.missions
    return web.json_response(
        {
            "paper": list(service.paper.__dict__.values()) if service.paper else None,
            "area": list(missions.area_m) if missions.area_m else None,
            "robots": sorted(service.runner.connected()),
            "operator": await request.app[OPERATOR].is_operator(request),
            "safety_distance_m": missions.safety_distance_m,
        }
    )


async def get_record(request: web.Request) -> web.Response:
    """`GET /api/missions/record`: the last finished run's record (planned vs driven, errors)."""
    last = _service(request).last
    if last is None:
        raise json_error(web.HTTPNotFound, "no run has finished yet")
    return web.json_response(last["record"])


async def get_image(request: web.Request) -> web.FileResponse:
    """`GET /api/missions/runs/<name>.png`: a finished drawing's planned-vs-driven image."""
    name = request.match_info["name"]
    path = _service(request).image_path(name) if _RUN_NAME.match(name) else None
    if path is None:
        raise json_error(web.HTTPNotFound, f"no image for run {name[:40]!r}")
    return web.FileResponse(path, headers={"Cache-Control": "no-store"})


def setup_mission_routes(app: web.Application) -> None:
    """Register the routes (the service itself comes with the missions cleanup context)."""
    app.router.add_get("/api/missions", get_progress)
    app.router.add_post("/api/missions", post_mission)
    app.router.add_post("/api/missions/start", _operator_action(lambda s: s.start_mission()))
    app.router.add_post("/api/missions/pause", _operator_action(lambda s: s.runner.pause()))
    app.router.add_post("/api/missions/resume", _operator_action(lambda s: s.runner.resume()))
    app.router.add_post("/api/missions/abort", _operator_action(lambda s: s.runner.abort()))
    app.router.add_get("/api/missions/record", get_record)
    app.router.add_get("/api/missions/runs/{name}.png", get_image)
    app.router.add_post("/api/drawings", post_drawing)
    app.router.add_get("/api/draw", get_draw_setup)
