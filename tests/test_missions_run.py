"""Server-side path following against the real server part with simulated TCP robots."""

from __future__ import annotations

import asyncio
import math

import pytest

from arena.app.keys import MISSIONS as MISSIONS_KEY
from arena.missions.runner import RunError, RunState
from arena.model.types import Pose2D
from tests.missions_kit import arena, facing, path_error
from tests.polling import eventually

pytestmark = pytest.mark.slow

MISSION = b"agent,x,y,t\n1,0.4,0.4,\n1,0.8,0.4,\n1,0.8,0.6,\n2,1.4,1.0,\n2,1.1,1.0,\n"


def poses_of(robot) -> list[Pose2D]:
    """The sim robot's true positions over time."""
    return [Pose2D(x, y, 0.0) for x, y, _ in robot.trace]


async def test_mission_robots_wait_for_each_other_then_follow_their_paths_and_stop() -> None:
    starts = {"r1": facing(0.25, 0.3, (0.4, 0.4)), "r2": facing(1.5, 1.1, (1.4, 1.0))}
    async with arena(starts) as a:
        await a.missions.load_upload("m.csv", MISSION)
        assert a.missions.mission.segment(1, 1).path[0] == (0.4, 0.4)  # micro API has it too
        a.missions.start_mission()
        runner = a.missions.runner
        progress = runner.progress()
        assert progress["state"] == "running" and not progress["released"]
        assert set(progress["holding_start"]) == {"r1", "r2"}
        await eventually(lambda: runner.released_at is not None, 15.0)
        for robot in a.robots.values():
            robot.trace.clear()  # from the start points on
        await eventually(lambda: runner.state is RunState.DONE, 20.0)
        r1, r2 = a.robots["r1"], a.robots["r2"]
        assert math.dist((r1.pose.x, r1.pose.y), (0.8, 0.6)) < 0.02
        assert math.dist((r2.pose.x, r2.pose.y), (1.1, 1.0)) < 0.02
        assert path_error([(0.4, 0.4), (0.8, 0.4), (0.8, 0.6)], poses_of(r1)) < 0.02
        assert path_error([(1.4, 1.0), (1.1, 1.0)], poses_of(r2)) < 0.02
        # each stopped at its end (the stop is on its way when the run says done)
        await eventually(lambda: r1.wheels == (0.0, 0.0) and r2.wheels == (0.0, 0.0), 1.0)
        record = a.missions.last["record"]
        assert record["outcome"] == "done" and record["kind"] == "mission"
        assert len(record["robots"]["r1"]["driven"]) > 20
        assert record["robots"]["r1"]["planned"][1]["points"][-1] == [0.8, 0.6]


async def test_a_microcontroller_agent_holds_the_start_until_it_says_ready() -> None:
    from aiohttp import ClientSession

    starts = {"r1": facing(0.3, 0.4, (0.4, 0.4))}
    async with arena(starts, micro=("m2",)) as a:
        await a.missions.load_upload(
            "m.csv", b"agent,x,y\n1,0.4,0.4\n1,0.6,0.4\nm2,1,1\n1,0.7,0.4\n"
        )
        a.missions.start_mission()
        runner = a.missions.runner
        await eventually(lambda: runner.progress()["robots"][0]["ready"], 10.0)
        await asyncio.sleep(0.3)
        progress = a.missions.progress()
        assert progress["holding_start"] == ["m2"] and not progress["released"]
        assert [(g["robot"], g["ready"]) for g in progress["mission"]["agents"]] == [
            ("r1", True),
            ("m2", False),
        ]
        url = f"http://127.0.0.1:{a.server.port}"
        async with ClientSession() as http:
            go = await (await http.get(f"{url}/agentGo/1")).json()
            assert go == {"ready": 0}
            assert (await http.put(f"{url}/agentReady/2", json={"ready": 1})).status == 200
            await eventually(lambda: runner.released_at is not None, 2.0)
            assert await (await http.get(f"{url}/agentGo/1")).json() == {"ready": 1}
        await eventually(lambda: runner.state is RunState.DONE, 15.0)
        assert a.robots["r1"].pose.x == pytest.approx(0.7, abs=0.02)


async def test_time_stamped_path_is_followed_on_schedule() -> None:
    starts = {"r1": facing(0.3, 0.5, (0.4, 0.5))}
    async with arena(starts) as a:
        await a.missions.load_upload("t.csv", b"agent,x,y,t\n1,0.4,0.5,0\n1,0.5,0.5,3\n")
        a.missions.start_mission()
        runner = a.missions.runner
        await eventually(lambda: runner.released_at is not None, 10.0)
        released = runner.released_at
        await eventually(lambda: runner.state is RunState.DONE, 15.0)
        took = a.missions.runner.record.ended_at - released
        assert 2.6 < took < 5.0  # 10 cm in 3 s, not in 0.7 s at cruise speed


async def test_lost_marker_lifts_the_pen_and_waits_then_resumes() -> None:
    starts = {"r1": facing(0.3, 0.4, (0.4, 0.4))}
    async with arena(starts) as a:
        a.missions.start_drawing([[(0.4, 0.4), (0.9, 0.4)]], None)
        runner = a.missions.runner
        robot = a.robots["r1"]
        await eventually(lambda: robot.pen_down and robot.pose.x > 0.55, 15.0)
        a.camera.hidden.add("r1")
        await eventually(lambda: not robot.pen_down and robot.wheels == (0.0, 0.0), 3.0)
        assert runner.progress()["robots"][0]["status"] == "marker lost"
        held = robot.pose.x
        a.camera.hidden.clear()
        await eventually(lambda: runner.state is RunState.DONE, 15.0)
        assert robot.pose.x > held + 0.1
        assert any("marker lost" in e["reason"] for e in a.missions.last["record"]["errors"])
        drawn = [Pose2D(x, y, 0.0) for x, y, down in robot.trace if down]
        assert path_error([(0.4, 0.4), (0.9, 0.4)], drawn) < 0.02


async def test_link_lost_pauses_the_others_and_the_operator_resumes() -> None:
    starts = {"r1": facing(0.3, 0.4, (0.4, 0.4)), "r2": facing(1.5, 1.0, (1.4, 1.0))}
    async with arena(starts) as a:
        a.missions.start_drawing([[(0.4, 0.4), (0.9, 0.4)], [(1.4, 1.0), (1.0, 1.0)]], None)
        runner = a.missions.runner
        r1, r2 = a.robots["r1"], a.robots["r2"]
        await eventually(lambda: r1.pen_down and r2.pen_down, 15.0)
        await r2.close()
        await eventually(lambda: runner.state is RunState.PAUSED, 3.0)
        assert "link to r2 lost" in runner.reason
        await eventually(lambda: r1.wheels == (0.0, 0.0) and not r1.pen_down, 2.0)
        with pytest.raises(RunError, match="r2 is still down"):
            runner.resume()
        r2.start()
        await eventually(lambda: a.app[MISSIONS_KEY].runner.connected().keys() >= {"r2"}, 5.0)
        runner.resume()
        await eventually(lambda: runner.state is RunState.DONE, 20.0)
        assert a.missions.last["record"]["outcome"] == "done"
