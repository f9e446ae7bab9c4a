"""The MicroPython-compatible reference client against the real micro API on loopback."""

from __future__ import annotations

import asyncio

import pytest
from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.access.auth import OperatorAuth
from arena.app.keys import BUS, CONFIG, MISSION
from arena.bus import POSES, Bus
from arena.http.micro import MicroApi, mission_of, setup_micro_api
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena_robot_clients.micro.arena_micro import ApiError, ArenaMicroClient
from tests.robots_kit import make_config


async def test_seed_calls_against_the_real_server():
    app = web.Application()
    app[CONFIG] = make_config(["m1", "m2"], pool_size=1, missions={"segment_size": 2})
    app[BUS] = Bus()
    app[MISSION] = mission_of(app[CONFIG])
    setup_micro_api(app, MicroApi(app[CONFIG], app[BUS], app[MISSION], OperatorAuth(None)))
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    try:
        app[BUS].publish(POSES, RobotPose("m1", 20, Pose2D(0.4, 0.3, -1.0), 1.0, PoseSource.CAMERA))
        app[MISSION].set_path(1, [[0, 0], [0.1, 0.1], [0.2, 0.2]])
        app[MISSION].set_path(2, [[1, 1]])
        one = ArenaMicroClient("127.0.0.1", server.port, agent_id=1)
        two = ArenaMicroClient("127.0.0.1", server.port, agent_id=2)

        def robot_session() -> tuple:
            position = one.localize()
            one.put_position(0.41, 0.29, -0.98)
            one.set_ready(1)
            before = one.get_ready()
            two.set_ready(1)
            return position, before, one.get_ready(), one.goal_path()

        position, before, after, path = await asyncio.to_thread(robot_session)
        assert position == (0.4, 0.3, -1.0)
        assert (before, after) == (False, True)
        assert path == [[0, 0], [0.1, 0.1], [0.2, 0.2]]
        assert app[MISSION].local(1).theta == -0.98
        with pytest.raises(ApiError) as err:
            await asyncio.to_thread(two.localize)  # m2 was never seen by tracking
        assert err.value.status == 503 and "not been located" in err.value.reason
    finally:
        await server.close()


async def test_replays_the_seed_firmware_sequence_with_segments_from_one():
    """The seed's Arduino loop, request by request over raw HTTP/1.0: get the position, put the
    local estimate, read goal<id>/1 .. goal<id>/<total>, set ready, poll go until 1."""
    from arena_robot_clients.micro.main import run

    app = web.Application()
    app[CONFIG] = make_config(["m1", "m2", "m3"], pool_size=1, missions={"segment_size": 3})
    app[BUS] = Bus()
    app[MISSION] = mission_of(app[CONFIG])
    setup_micro_api(app, MicroApi(app[CONFIG], app[BUS], app[MISSION], OperatorAuth(None)))
    seen: list[str] = []

    @web.middleware
    async def log(request: web.Request, handler):
        seen.append(f"{request.method} {request.path}")
        return await handler(request)

    app.middlewares.append(log)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    try:
        app[BUS].publish(POSES, RobotPose("m3", 22, Pose2D(0.5, 0.6, 0.2), 1.0, PoseSource.CAMERA))
        path = [[0.1 * k, 0.05 * k] for k in range(8)]  # 8 points: segments of 3, 3 and 2
        app[MISSION].set_path(3, path)
        app[MISSION].set_path(1, [[1, 1]])
        app[MISSION].set_ready(1, True)
        three = ArenaMicroClient("127.0.0.1", server.port, agent_id=3)
        got = await asyncio.to_thread(run, three, 20, 0.01)
        assert got == path
        assert seen[:5] == [
            "GET /agents/3",
            "PUT /agentsLocal/3",
            "GET /goal3/1",
            "GET /goal3/2",
            "GET /goal3/3",
        ]
        assert seen[5:7] == ["PUT /agentReady/3", "GET /agentGo/1"]
        second = await asyncio.to_thread(three.goal, 2)
        assert second["id"] == 2 and second["total"] == 3 and second["path"] == path[3:6]
        assert app[MISSION].local(3).x == 0.5
        with pytest.raises(ApiError) as err:
            await asyncio.to_thread(three.goal, 4)  # past the last segment
        assert err.value.status == 404
    finally:
        await server.close()
