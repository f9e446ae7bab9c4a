"""The microcontroller HTTP API over a real aiohttp server: routes, validation, mission state."""

from __future__ import annotations

import aiohttp
import pytest
from aiohttp import web
from aiohttp.test_utils import TestClient, TestServer

from arena.access.auth import OperatorAuth
from arena.app.keys import BUS, CAMERAS, CONFIG, MISSION
from arena.bus import POSES, Bus
from arena.http.micro import MicroApi, mission_of, setup_micro_api
from arena.model.mission import LocalEstimate, Mission, MissionError, cut_path
from arena.model.types import Pose2D, PoseSource, RobotPose
from tests.http_kit import served_config, serving
from tests.robots_kit import make_config


@pytest.fixture
async def client():
    """A test client of an app with only the micro API, three agents, segment size 3."""
    app = web.Application()
    app[CONFIG] = make_config(["a", "b", "c"], pool_size=1, missions={"segment_size": 3})
    app[BUS] = Bus()
    app[MISSION] = mission_of(app[CONFIG])
    setup_micro_api(app, MicroApi(app[CONFIG], app[BUS], app[MISSION], OperatorAuth(None)))
    async with TestClient(TestServer(app)) as test_client:
        yield test_client


async def test_agent_position_comes_from_tracking(client):
    response = await client.get("/agents/2")
    assert response.status == 503
    pose = RobotPose("b", 21, Pose2D(1.23456, -0.5, 1.5), t=3.0, source=PoseSource.FUSED)
    client.app[BUS].publish(POSES, pose)
    response = await client.get("/agents/2")
    assert response.status == 200
    assert await response.json() == {"id": 2, "position": [1.2346, -0.5, 1.5]}
    assert (await client.get("/agents/9")).status == 404
    bad = await client.get("/agents/x1")
    assert bad.status == 400 and "not a positive integer" in (await bad.json())["error"]


async def test_local_estimate_is_validated_and_kept(client):
    ok = await client.put("/agentsLocal/1", json={"position": [0.5, 0.25, 3.0]})
    assert ok.status == 200
    local = client.app[MISSION].local(1)
    assert (local.x, local.y, local.theta) == (0.5, 0.25, 3.0)
    cases = [
        (b"{not json", "not valid JSON"),
        (b"\xff\xfe", "not UTF-8"),
        (b"[1,2,3]", "JSON object"),
        (b'{"position": [1, 2]}', "[x, y, theta]"),
        (b'{"position": [1, "2", 3]}', "y must be a number"),
        (b'{"position": [1e9, 2, 3]}', "x must be within +-1000"),
        (b'{"position": [1, 2, true]}', "theta must be a number"),
        (b'{"id": 2, "position": [1, 2, 3]}', "does not match"),
        (b'{"position": [1, 2, 3], "pad": "' + b"x" * 2000 + b'"}', "larger than 1024"),
    ]
    for body, reason in cases:
        response = await client.put("/agentsLocal/1", data=body)
        assert response.status == 400, body
        assert reason in (await response.json())["error"], body
    assert (await client.put("/agentsLocal/7", json={"position": [0, 0, 0]})).status == 404


async def test_goal_segments_ready_and_go(client):
    mission = client.app[MISSION]
    mission.set_path(1, [[0, 0], [0.1, 0], [0.2, 0], [0.3, 0.1], [0.4, 0.2]])
    mission.set_path(3, [[1, 1]])
    first = await (await client.get("/goal1/1")).json()
    assert first == {"id": 1, "total": 2, "dt": 0.5, "path": [[0, 0], [0.1, 0], [0.2, 0]]}
    second = await (await client.get("/goal1/2")).json()
    assert second["id"] == 2 and second["path"] == [[0.3, 0.1], [0.4, 0.2]]
    assert (await client.get("/goal1/3")).status == 404
    assert (await client.get("/goal1/0")).status == 404  # numbered from 1, as the seed firmware
    assert (await client.get("/goal1/-1")).status == 400
    empty = await (await client.get("/goal2/1")).json()
    assert empty == {"id": 1, "total": 0, "dt": 0.5, "path": []}
    assert await (await client.get("/agentGo/1")).json() == {"ready": 0}
    assert (await client.put("/agentReady/1", json={"ready": 1})).status == 200
    assert await (await client.get("/agentGo/1")).json() == {"ready": 0}
    for body in (b'{"ready": 2}', b'{"ready": "1"}', b'{"ready": 1.0}', b"{}"):
        response = await client.put("/agentReady/3", data=body)
        assert response.status == 400 and "ready must be 0 or 1" in (await response.json())["error"]
    assert (await client.put("/agentReady/3", json={"ready": 1})).status == 200
    assert await (await client.get("/agentGo/1")).json() == {"ready": 1}  # agent 2 has no path
    assert await (await client.get("/agentReady/3")).json() == {"id": 3, "ready": 1}
    assert (await client.put("/agentReady/3", json={"ready": 0})).status == 200
    assert await (await client.get("/agentReady/3")).json() == {"id": 3, "ready": 0}
    # Once every agent was ready, go stays 1 until the run ends.
    assert await (await client.get("/agentGo/1")).json() == {"ready": 1}
    assert (await client.get("/agentGo/2")).status == 404
    assert (await client.get("/agentReady/9")).status == 404


def test_mission_state_rules():
    mission = Mission([1, 2], segment_size=2, dt_s=0.25)
    changes = []
    unsubscribe = mission.subscribe(lambda: changes.append(mission.state()))
    assert not mission.go
    mission.set_ready(1, True)
    mission.set_ready(2, True)
    assert mission.go  # without paths every agent is a member
    mission.set_ready(1, False)
    assert mission.go  # go stays once it was given
    mission.end_run()
    assert not mission.go and not mission.is_ready(2)  # the next run asks again
    mission.set_go(True)
    assert mission.go  # the operator's go
    mission.set_go(False)
    assert not mission.go
    assert [c.go for c in changes] == [False, True, True, False, True, False]
    unsubscribe()
    mission.set_ready(1, True)
    assert len(changes) == 6
    mission.set_ready(2, True)
    mission.set_path(2, [(0, 0), (1, 1), (2, 2)])
    assert mission.go is False  # a new path asks for a new ready
    assert mission.members == {2}
    with pytest.raises(MissionError, match="unknown agent 3"):
        mission.set_ready(3, True)
    with pytest.raises(MissionError, match="point 1"):
        mission.set_path(1, [(0, 0), (float("nan"), 0)])
    assert cut_path([(0, 0)] * 5, 2) == [((0, 0), (0, 0))] * 2 + [((0, 0),)]
    assert cut_path([], 4) == []


def test_segment_dt_comes_from_the_mission_files_times():
    mission = Mission([1, 2], segment_size=3, dt_s=0.5)
    mission.set_path(1, [(0, 0), (0.1, 0), (0.2, 0), (0.3, 0), (0.4, 0)], [0, 2, 4, 7, 8])
    mission.set_path(2, [(0, 0), (1, 0), (2, 0), (3, 0)])
    assert [mission.segment(1, n).dt for n in (1, 2)] == [2.0, 1.0]  # (4-0)/2, (8-7)/1
    assert [mission.segment(2, n).dt for n in (1, 2)] == [0.5, 0.5]  # untimed: missions.dt_s
    lone = Mission([1], segment_size=2, dt_s=0.5)
    lone.set_path(1, [(0, 0), (1, 0), (2, 0)], [1.0, 1.5, 3.0])
    assert [lone.segment(1, n).dt for n in (1, 2)] == [
        0.5,
        1.5,
    ]  # a lone point: from the one before
    with pytest.raises(MissionError, match="2 times for 3 points"):
        lone.set_path(1, [(0, 0), (1, 0), (2, 0)], [1.0, 2.0])


def test_restore_keeps_ready_and_go_only_for_the_same_paths():
    first = Mission([1, 2], segment_size=2, dt_s=0.5)
    first.set_path(1, [(0, 0), (1, 1)])
    first.set_ready(1, True)
    first.report_local(LocalEstimate(2, 0.5, 0.25, 1.0, 7.0))
    state = first.state()
    assert state.go and state.ready == {1}
    same = Mission([1, 2], segment_size=2, dt_s=0.5)
    same.set_path(1, [(0, 0), (1, 1)])
    same.restore(state)
    assert same.go and same.is_ready(1) and same.local(2) == state.local[0]
    other = Mission([1, 2], segment_size=2, dt_s=0.5)
    other.set_path(1, [(0, 0), (1, 2)])  # another mission: its flags are not these
    other.restore(state)
    assert not other.go and not other.is_ready(1) and other.local(2) is not None
    fewer = Mission([1], segment_size=2, dt_s=0.5)
    fewer.set_path(1, [(0, 0), (1, 1)])
    fewer.restore(state)
    assert fewer.local(2) is None  # agent 2 left the arena


async def test_local_estimate_is_shown_to_the_operator():
    from arena.http.state import StateRoutes, setup_state

    app = web.Application()
    app[CONFIG] = make_config(["a", "b"], pool_size=1)
    app[BUS] = Bus()
    app[MISSION] = mission_of(app[CONFIG])
    setup_micro_api(app, MicroApi(app[CONFIG], app[BUS], app[MISSION], OperatorAuth(None)))
    setup_state(
        app,
        StateRoutes(
            app[CONFIG],
            app[BUS],
            lambda: app.get(CAMERAS, {}),
            app.get(MISSION),
            OperatorAuth(None),
        ),
    )
    async with TestClient(TestServer(app)) as client:
        robots = (await (await client.get("/api/robots")).json())["robots"]
        assert [r["local"] for r in robots] == [None, None]
        put = await client.put("/agentsLocal/2", json={"position": [0.7, -0.2, 1.25]})
        assert put.status == 200
        robots = (await (await client.get("/api/robots")).json())["robots"]
        assert robots[0]["local"] is None
        local = robots[1]["local"]
        assert robots[1]["name"] == "b"
        assert (local["x"], local["y"], local["theta"]) == (0.7, -0.2, 1.25)
        assert isinstance(local["t"], float)


async def test_the_served_micro_api_reads_the_poses_the_servers_bus_carries(tmp_path, pg_database):
    async with serving(served_config(tmp_path), pg_database) as served:
        agent = served.config.robots[0].agent_id
        pose = RobotPose("r1", 20, Pose2D(0.5, 0.25, 0.125), 1.0, PoseSource.CAMERA)
        served.app[BUS].publish(POSES, pose)  # as the tracker publishes it
        async with (
            aiohttp.ClientSession() as http,
            http.get(f"{served.url}/agents/{agent}") as response,
        ):
            assert response.status == 200, await response.text()
            assert (await response.json())["position"] == [0.5, 0.25, 0.125]
