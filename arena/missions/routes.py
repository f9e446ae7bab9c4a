"""REST routes of missions and drawings: progress for everyone; upload, start, pause, resume, abort
and drawing for the signed-in operator; drawing and quitting one robot's drawing for whoever holds
that robot's drawing token (`draw_token` in its [[robots]] table, sent as `X-Draw-Token`)."""

from __future__ import annotations

import hmac
import io
import re
from collections.abc import Awaitable, Callable
from typing import Any

import segno
from aiohttp import web

from arena.access.auth import OperatorAuth
from arena.jsonapi import BodyCaps, json_error, read_body, read_json_object
from arena.missions.files import MissionFileError
from arena.missions.runner import RunError
from arena.missions.service import MissionService, strokes_from_json

MISSION_UPLOAD = "/api/missions"  # its body cap is missions.max_file_bytes (arena.app.body_caps)
_RUN_NAME = re.compile(r"^[0-9]{8}-[0-9]{6}-(mission|drawing)$")
_FILE_NAME = re.compile(r"^[\w .-]{1,100}\.(csv|json|xlsx)$", re.IGNORECASE)

DRAW_TOKEN_HEADER = "X-Draw-Token"
BAD_DRAW_TOKEN = (
    "this drawing link is not valid for any robot: ask the operator for the robot's link"
)

Handler = Callable[[web.Request], Awaitable[web.StreamResponse]]


class MissionRoutes:
    """The missions' and drawings' routes over the service (`missions()`, started by its
    cleanup context), the operator session and the body caps (arena.app.body_caps: the guard
    refuses a larger declared body by the same cap, arena.http.guard.declared_size_cap)."""

    def __init__(
        self, missions: Callable[[], MissionService], auth: OperatorAuth, caps: BodyCaps
    ) -> None:
        self._missions = missions
        self._auth = auth
        self._caps = caps

    def drawer_of(self, request: web.Request) -> str | None:
        """The robot whose drawing token the request carries (None: it carries none); 403 when the
        token is no robot's. Every robot's token is compared, in constant time."""
        given = request.headers.get(DRAW_TOKEN_HEADER)
        if given is None:
            return None
        offered = given.encode("utf-8", "replace")
        found = None
        for robot in self._missions().config.robots:
            if robot.draw_token is not None and hmac.compare_digest(
                robot.draw_token.encode(), offered
            ):
                found = robot.name
        if found is None:
            raise json_error(web.HTTPForbidden, BAD_DRAW_TOKEN)
        return found

    async def get_progress(self, request: web.Request) -> web.Response:
        """`GET /api/missions`: the run, the loaded mission's agents and the last finished run."""
        return web.json_response(self._missions().progress())

    async def post_mission(self, request: web.Request) -> web.Response:
        """`POST /api/missions?name=goals.csv` with the file as the body (operator)."""
        await self._auth.require(request)
        name = request.query.get("name", "")
        if not _FILE_NAME.match(name):
            raise json_error(
                web.HTTPBadRequest, "name must be a file name ending .csv, .json or .xlsx"
            )
        data = await read_body(request, self._caps.of(request.path))
        try:
            plan = await self._missions().load_upload(name, data)
        except MissionFileError as err:
            raise json_error(web.HTTPBadRequest, str(err)) from None
        except RunError as err:
            raise json_error(web.HTTPConflict, str(err)) from None
        agents = {str(agent): len(points) for agent, points in sorted(plan.paths.items())}
        return web.json_response({"loaded": plan.source, "timed": plan.timed, "points": agents})

    def operator_action(self, action: Callable[[MissionService], Any]) -> Handler:
        """A POST route that runs `action` on the service for the operator (409 when refused)."""

        async def handler(request: web.Request) -> web.Response:
            """Check the session, act, answer with the progress."""
            await self._auth.require(request)
            try:
                action(self._missions())
            except RunError as err:
                raise json_error(web.HTTPConflict, str(err)) from None
            return web.json_response(self._missions().progress())

        return handler

    async def post_drawing(self, request: web.Request) -> web.Response:
        """`POST /api/drawings` `{"strokes": [[[x, y], ...], ...], "robots": [names]?}` (operator, or
        a robot's drawing token: that robot alone): the strokes clipped to the paper, shared out and
        drawn."""
        drawer = self.drawer_of(request)
        if drawer is None:
            await self._auth.require(request)
        body = await read_json_object(request, self._caps.of(request.path))
        robots = body.get("robots")
        if robots is not None and not (
            isinstance(robots, list) and robots and all(isinstance(r, str) for r in robots)
        ):
            raise json_error(web.HTTPBadRequest, "robots must be a list of robot names")
        if drawer is not None:
            if robots not in (None, [drawer]):
                raise json_error(web.HTTPForbidden, f"this drawing link draws with {drawer} only")
            robots = [drawer]
        try:
            strokes = strokes_from_json(body.get("strokes"))
            program, outside = self._missions().start_drawing(strokes, robots)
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

    async def get_draw_setup(self, request: web.Request) -> web.Response:
        """`GET /api/draw`: what the drawing page needs: paper, area, robots seen, operator or not,
        and the robot of the drawing token sent (`drawer`), whose page sees only that robot."""
        service = self._missions()
        missions = service.config.missions
        drawer = self.drawer_of(request)
        robots = sorted(service.runner.connected())
        return web.json_response(
            {
                "paper": list(service.paper.__dict__.values()) if service.paper else None,
                "area": list(missions.area_m) if missions.area_m else None,
                "robots": robots if drawer is None else [r for r in robots if r == drawer],
                "drawer": drawer,
                "operator": await self._auth.is_operator(request),
                "safety_distance_m": missions.safety_distance_m,
            }
        )

    async def post_draw_quit(self, request: web.Request) -> web.Response:
        """`POST /api/draw/quit` (a robot's drawing token): that robot stops now and its own drawing
        ends; a run with other robots is the operator's to stop (403)."""
        drawer = self.drawer_of(request)
        if drawer is None:
            raise json_error(
                web.HTTPForbidden, f"needs a robot's drawing link ({DRAW_TOKEN_HEADER})"
            )
        try:
            self._missions().quit_drawing(drawer)
        except PermissionError as err:
            raise json_error(web.HTTPForbidden, str(err)) from None
        return web.json_response(self._missions().progress())

    async def get_draw_links(self, request: web.Request) -> web.Response:
        """`GET /api/draw/links` (operator): each robot with a drawing token and its page's path
        (the token in the fragment, which browsers never send to a server)."""
        await self._auth.require(request)
        robots = self._missions().config.robots
        links = {r.name: f"/draw#token={r.draw_token}" for r in robots if r.draw_token is not None}
        return web.json_response({"links": links}, headers={"Cache-Control": "no-store"})

    async def get_draw_link_qr(self, request: web.Request) -> web.Response:
        """`GET /api/draw/links/<robot>.svg` (operator): a QR code of the robot's drawing link as
        this request reached the server (scheme and host), for a phone to scan."""
        await self._auth.require(request)
        name = request.match_info["robot"]
        robot = self._missions().config.robot(name)
        if robot is None or robot.draw_token is None:
            raise json_error(web.HTTPNotFound, f"no drawing link for robot {name[:40]!r}")
        url = f"{request.scheme}://{request.host}/draw#token={robot.draw_token}"
        svg = io.BytesIO()
        segno.make(url, error="m").save(svg, kind="svg", scale=5, border=4, xmldecl=False)
        return web.Response(
            body=svg.getvalue(), content_type="image/svg+xml", headers={"Cache-Control": "no-store"}
        )

    async def get_record(self, request: web.Request) -> web.Response:
        """`GET /api/missions/record`: the last finished run's record (planned vs driven, errors)."""
        last = self._missions().last
        if last is None:
            raise json_error(web.HTTPNotFound, "no run has finished yet")
        return web.json_response(last["record"])

    async def get_image(self, request: web.Request) -> web.FileResponse:
        """`GET /api/missions/runs/<name>.png`: a finished drawing's planned-vs-driven image."""
        name = request.match_info["name"]
        path = self._missions().image_path(name) if _RUN_NAME.match(name) else None
        if path is None:
            raise json_error(web.HTTPNotFound, f"no image for run {name[:40]!r}")
        return web.FileResponse(path, headers={"Cache-Control": "no-store"})


def setup_mission_routes(app: web.Application, routes: MissionRoutes) -> None:
    """Register the missions' and drawings' routes."""
    app.router.add_get("/api/missions", routes.get_progress)
    app.router.add_post(MISSION_UPLOAD, routes.post_mission)
    app.router.add_post("/api/missions/start", routes.operator_action(lambda s: s.start_mission()))
    app.router.add_post("/api/missions/pause", routes.operator_action(lambda s: s.runner.pause()))
    app.router.add_post("/api/missions/resume", routes.operator_action(lambda s: s.runner.resume()))
    app.router.add_post("/api/missions/abort", routes.operator_action(lambda s: s.runner.abort()))
    app.router.add_get("/api/missions/record", routes.get_record)
    app.router.add_get("/api/missions/runs/{name}.png", routes.get_image)
    app.router.add_post("/api/drawings", routes.post_drawing)
    app.router.add_get("/api/draw", routes.get_draw_setup)
    app.router.add_post("/api/draw/quit", routes.post_draw_quit)
    app.router.add_get("/api/draw/links", routes.get_draw_links)
    app.router.add_get("/api/draw/links/{robot}.svg", routes.get_draw_link_qr)
