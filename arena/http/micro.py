"""The microcontroller HTTP API (the seed's Arduino routes): position, local pose, goals, go.

Besides the robots' own routes, the host side of the earlier system: every agent's position and
own estimate (`GET /agents`, `GET /agentsLocal[/<id>]`), an agent's ready flag
(`GET /agentReady/<id>`) and the operator's go (`PUT /agentGo/1`). The answers have the shapes of
the earlier system's json-server resources: objects with an `id`, lists of them for a collection.
"""

from __future__ import annotations

import hmac
import time
from typing import Any

from aiohttp import web

from arena.access.auth import OperatorAuth
from arena.bus import POSES, Bus
from arena.config import ArenaConfig
from arena.jsonapi import json_error, read_json_object
from arena.model.mission import (
    MAX_COORDINATE_M,
    LocalEstimate,
    Mission,
    MissionError,
    UnknownAgent,
)
from arena.model.numbers import NumberError, finite_number

MAX_BODY_BYTES = 1024
AGENT_TOKEN_HEADER = "X-Agent-Token"
MISSION_IDS = (1,)


def _digits(raw: str) -> bool:
    """Whether a URL part is 1-6 ASCII digits (str.isdigit also accepts '²' and '١', which
    int() then refuses or reads as another number)."""
    return 0 < len(raw) <= 6 and raw.isascii() and raw.isdigit()


def _agent(request: web.Request, mission: Mission) -> int:
    """Read the agent id from the URL; 400 if it is not a number, 404 if not in the mission."""
    raw = request.match_info["agent"]
    if not _digits(raw):
        raise json_error(web.HTTPBadRequest, f"agent id {raw[:16]!r} is not a positive integer")
    agent_id = int(raw)
    if agent_id not in mission.agent_ids:
        raise json_error(web.HTTPNotFound, f"unknown agent {agent_id}")
    return agent_id


async def _body(request: web.Request) -> dict[str, Any]:
    """The JSON object body, at most MAX_BODY_BYTES, whatever the content type says."""
    return await read_json_object(request, MAX_BODY_BYTES, web.HTTPBadRequest)


def _number(value: Any, what: str, limit: float) -> float:
    """Check a JSON value is a finite number within +-limit and return it as a float; else 400."""
    try:
        return finite_number(value, limit)
    except NumberError as err:
        raise json_error(web.HTTPBadRequest, f"{what} {err}") from None


def _own(mission: Mission, agent_id: int) -> list[float] | None:
    """The agent's own last reported `[x, y, theta]`, or None."""
    local = mission.local(agent_id)
    return None if local is None else [local.x, local.y, local.theta]


def _mission_id(request: web.Request) -> int:
    """The mission number of `/agentGo/<n>` (only 1 exists); 404 otherwise."""
    raw = request.match_info["mission"]
    if not _digits(raw) or int(raw) not in MISSION_IDS:
        raise json_error(web.HTTPNotFound, f"unknown mission {raw[:16]!r}")
    return int(raw)


class MicroApi:
    """The routes' handlers, over the mission state, the tracked poses and the operator session."""

    def __init__(self, config: ArenaConfig, bus: Bus, mission: Mission, auth: OperatorAuth) -> None:
        self._config = config
        self._bus = bus
        self._mission = mission
        self._auth = auth
        self._agent_robot = {r.agent_id: r.name for r in config.robots}

    async def _check_agent(self, request: web.Request, agent_id: int) -> None:
        """403 unless the request comes from the agent (its `agent_token`, when one is configured,
        as header X-Agent-Token or query parameter `token`) or from the operator."""
        robot = self._config.robot(self._agent_robot[agent_id])
        expected = robot.agent_token if robot is not None else None
        if expected is None:
            return
        given = request.headers.get(AGENT_TOKEN_HEADER) or request.query.get("token") or ""
        if hmac.compare_digest(given.encode(), expected.encode()) or await self._auth.is_operator(
            request
        ):
            return
        raise json_error(
            web.HTTPForbidden, f"agent {agent_id} needs its agent_token ({AGENT_TOKEN_HEADER})"
        )

    def _tracked(self, request: web.Request, agent_id: int) -> list[float] | None:
        """The agent's tracked `[x, y, theta]`, or None before it was located."""
        robot = self._agent_robot[agent_id]
        pose = self._bus.latest(POSES).get(robot)
        if pose is None:
            return None
        return [round(pose.pose.x, 4), round(pose.pose.y, 4), round(pose.pose.yaw, 4)]

    async def get_agent(self, request: web.Request) -> web.Response:
        """`GET /agents/<id>` -> `{"id": id, "position": [x, y, theta]}` from tracking."""
        mission = self._mission
        agent_id = _agent(request, mission)
        position = self._tracked(request, agent_id)
        if position is None:
            raise json_error(
                web.HTTPServiceUnavailable, f"agent {agent_id} has not been located yet"
            )
        return web.json_response({"id": agent_id, "position": position})

    async def get_agents(self, request: web.Request) -> web.Response:
        """`GET /agents` -> `[{"id", "position"}]` of every agent (`position` null until located)."""
        mission = self._mission
        return web.json_response(
            [{"id": a, "position": self._tracked(request, a)} for a in sorted(mission.agent_ids)]
        )

    async def get_locals(self, request: web.Request) -> web.Response:
        """`GET /agentsLocal` -> `[{"id", "position"}]`: every agent's own estimate (null: none)."""
        mission = self._mission
        return web.json_response(
            [{"id": a, "position": _own(mission, a)} for a in sorted(mission.agent_ids)]
        )

    async def get_local(self, request: web.Request) -> web.Response:
        """`GET /agentsLocal/<id>` -> `{"id", "position": [x, y, theta]}`, what the agent last put."""
        mission = self._mission
        agent_id = _agent(request, mission)
        position = _own(mission, agent_id)
        if position is None:
            raise json_error(
                web.HTTPNotFound, f"agent {agent_id} has not sent its own estimate yet"
            )
        return web.json_response({"id": agent_id, "position": position})

    async def get_ready(self, request: web.Request) -> web.Response:
        """`GET /agentReady/<id>` -> `{"id", "ready": 0|1}`."""
        mission = self._mission
        agent_id = _agent(request, mission)
        return web.json_response({"id": agent_id, "ready": int(mission.is_ready(agent_id))})

    async def put_local(self, request: web.Request) -> web.Response:
        """`PUT /agentsLocal/<id>` `{"position": [x, y, theta]}`: the robot's own estimate, kept."""
        mission = self._mission
        agent_id = _agent(request, mission)
        await self._check_agent(request, agent_id)
        data = await _body(request)
        if "id" in data and data["id"] != agent_id:
            raise json_error(
                web.HTTPBadRequest, f"body id {data['id']!r} does not match {agent_id}"
            )
        position = data.get("position")
        if not isinstance(position, list) or len(position) != 3:
            raise json_error(web.HTTPBadRequest, "position must be [x, y, theta]")
        x = _number(position[0], "x", MAX_COORDINATE_M)
        y = _number(position[1], "y", MAX_COORDINATE_M)
        theta = _number(position[2], "theta", 100.0)
        mission.report_local(LocalEstimate(agent_id, x, y, theta, time.monotonic()))
        return web.json_response({"id": agent_id, "position": [x, y, theta]})

    async def get_goal(self, request: web.Request) -> web.Response:
        """`GET /goal<id>/<segment>` -> `{"id": segment, "total": n, "dt": s, "path": [[x, y]...]}`,
        segments numbered from 1 as the seed's firmware reads them."""
        mission = self._mission
        agent_id = _agent(request, mission)
        raw = request.match_info["segment"]
        if not _digits(raw):
            raise json_error(web.HTTPBadRequest, f"segment {raw[:16]!r} is not a positive integer")
        try:
            segment = mission.segment(agent_id, int(raw))
        except MissionError as err:
            raise json_error(web.HTTPNotFound, str(err)) from None
        return web.json_response(
            {
                "id": segment.id,
                "total": segment.total,
                "dt": segment.dt,
                "path": [list(p) for p in segment.path],
            }
        )

    async def put_ready(self, request: web.Request) -> web.Response:
        """`PUT /agentReady/<id>` `{"ready": 1}` (or 0, true, false)."""
        mission = self._mission
        agent_id = _agent(request, mission)
        await self._check_agent(request, agent_id)
        data = await _body(request)
        ready = data.get("ready")
        if ready not in (0, 1) or isinstance(ready, float):
            raise json_error(web.HTTPBadRequest, "ready must be 0 or 1")
        try:
            mission.set_ready(agent_id, bool(ready))
        except UnknownAgent as err:
            raise json_error(web.HTTPNotFound, str(err)) from None
        return web.json_response({"id": agent_id, "ready": int(bool(ready))})

    async def get_go(self, request: web.Request) -> web.Response:
        """`GET /agentGo/1` -> `{"ready": 1}` once every agent of the mission was ready (it stays
        1 until the run ends, whatever an agent says after)."""
        _mission_id(request)
        return web.json_response({"ready": int(self._mission.go)})

    async def put_go(self, request: web.Request) -> web.Response:
        """`PUT /agentGo/1` `{"ready": 1}` (operator): go now; `{"ready": 0}` ends the run (every
        agent must say ready again)."""
        mission_id = _mission_id(request)
        await self._auth.require(request)
        data = await _body(request)
        go = data.get("ready")
        if go not in (0, 1) or isinstance(go, float):
            raise json_error(web.HTTPBadRequest, "ready must be 0 or 1")
        self._mission.set_go(bool(go))
        return web.json_response({"id": mission_id, "ready": int(self._mission.go)})


def mission_of(config: ArenaConfig) -> Mission:
    """The path mission of the configured robots' agents (build_app makes the one of the app)."""
    return Mission(
        (r.agent_id for r in config.robots), config.missions.segment_size, config.missions.dt_s
    )


def setup_micro_api(app: web.Application, api: MicroApi) -> None:
    """Register the routes of `api` on `app`."""
    app.router.add_get("/agents", api.get_agents)
    app.router.add_get("/agents/{agent}", api.get_agent)
    app.router.add_get("/agentsLocal", api.get_locals)
    app.router.add_get("/agentsLocal/{agent}", api.get_local)
    app.router.add_put("/agentsLocal/{agent}", api.put_local)
    app.router.add_get("/goal{agent}/{segment}", api.get_goal)
    app.router.add_get("/agentReady/{agent}", api.get_ready)
    app.router.add_put("/agentReady/{agent}", api.put_ready)
    app.router.add_get("/agentGo/{mission}", api.get_go)
    app.router.add_put("/agentGo/{mission}", api.put_go)
