"""Seed 000's host-side routes on the whole server: every agent's position and own estimate,
ready, the operator's go; go stays once every agent was ready; ready, go and the agents' own
estimates kept in PostgreSQL across a restart; `dt` from the mission file's own times."""

from __future__ import annotations

from pathlib import Path

import asyncpg
import pytest
from aiohttp import ClientSession

from arena.app.keys import BUS
from arena.bus import POSES
from arena.missions.files import Area, load_mission
from arena.model.types import Pose2D, PoseSource, RobotPose
from tests.http_kit import served_config, serving
from tests.operator_kit import operator_cookie

pytestmark = pytest.mark.slow

TIMED = b"agent,x,y,t\nr1,0.5,0.4,0\nr1,0.7,0.4,2\nr1,0.9,0.4,5\nr2,1.0,1.0,0\nr2,1.2,1.0,1\n"
OTHER = b"agent,x,y\nr1,0.5,0.5\nr2,1.0,0.5\n"
AREA = {"area_m": [0.0, 0.0, 2.0, 1.5], "segment_size": 2}


def plan(data: bytes):
    return load_mission("goals.csv", data, {"r1": 1, "r2": 2}, Area(0.0, 0.0, 2.0, 1.5))


async def get(http: ClientSession, url: str) -> tuple[int, object]:
    async with http.get(url) as answer:
        return answer.status, await answer.json()


async def test_seed_routes_and_state_across_restarts(tmp_path: Path, pg_database: str) -> None:
    config = served_config(tmp_path, missions=AREA)
    async with serving(config, pg_database, mission=plan(TIMED)) as served, ClientSession() as http:
        url = served.url
        bus = served.app[BUS]
        bus.publish(POSES, RobotPose("r1", 20, Pose2D(0.51234, 0.4, 0.1), 1.0, PoseSource.FUSED))
        assert await get(http, f"{url}/agents") == (
            200,
            [{"id": 1, "position": [0.5123, 0.4, 0.1]}, {"id": 2, "position": None}],
        )
        assert await get(http, f"{url}/agentsLocal") == (
            200,
            [{"id": 1, "position": None}, {"id": 2, "position": None}],
        )
        status, body = await get(http, f"{url}/agentsLocal/2")
        assert status == 404 and "has not sent its own estimate" in body["error"]
        put = await http.put(f"{url}/agentsLocal/2", json={"position": [1.1, 0.9, -0.5]})
        assert put.status == 200
        assert await get(http, f"{url}/agentsLocal/2") == (
            200,
            {"id": 2, "position": [1.1, 0.9, -0.5]},
        )
        # dt from the file's times: r1's segments are (0, 2) and (5) -> 2 s and 3 s.
        assert (await get(http, f"{url}/goal1/1"))[1]["dt"] == 2.0
        assert (await get(http, f"{url}/goal1/2"))[1]["dt"] == 3.0
        assert (await get(http, f"{url}/goal2/1"))[1]["dt"] == 1.0
        assert await get(http, f"{url}/agentReady/1") == (200, {"id": 1, "ready": 0})
        await http.put(f"{url}/agentReady/1", json={"ready": 1})
        assert await get(http, f"{url}/agentGo/1") == (200, {"ready": 0})
        await http.put(f"{url}/agentReady/2", json={"ready": 1})
        assert await get(http, f"{url}/agentGo/1") == (200, {"ready": 1})
        await http.put(f"{url}/agentReady/2", json={"ready": 0})  # an agent re-sends ready 0
        assert await get(http, f"{url}/agentGo/1") == (200, {"ready": 1})  # go stays
        assert await get(http, f"{url}/agentReady/2") == (200, {"id": 2, "ready": 0})
        refused = await http.put(f"{url}/agentGo/1", json={"ready": 0})
        assert refused.status == 403  # the operator's
    rows = await stored(pg_database)
    assert rows["go"] is True
    assert rows["agents"] == {1: (True, None), 2: (False, (1.1, 0.9, -0.5))}

    # Restart with the same mission: ready, go and the estimate are back.
    async with serving(config, pg_database, mission=plan(TIMED)) as served, ClientSession() as http:
        url = served.url
        assert await get(http, f"{url}/agentGo/1") == (200, {"ready": 1})
        assert await get(http, f"{url}/agentReady/1") == (200, {"id": 1, "ready": 1})
        assert await get(http, f"{url}/agentReady/2") == (200, {"id": 2, "ready": 0})
        assert await get(http, f"{url}/agentsLocal/2") == (
            200,
            {"id": 2, "position": [1.1, 0.9, -0.5]},
        )
        headers = {"Cookie": await operator_cookie(url)}
        for body, error in ((b'{"ready": 2}', "ready must be 0 or 1"), (b"[]", "JSON object")):
            bad = await http.put(f"{url}/agentGo/1", data=body, headers=headers)
            assert bad.status == 400 and error in (await bad.json())["error"]
        ended = await http.put(f"{url}/agentGo/1", json={"ready": 0}, headers=headers)
        assert await ended.json() == {"id": 1, "ready": 0}
        assert await get(http, f"{url}/agentReady/1") == (200, {"id": 1, "ready": 0})
        started = await http.put(f"{url}/agentGo/1", json={"ready": 1}, headers=headers)
        assert await started.json() == {"id": 1, "ready": 1}
    assert (await stored(pg_database))["go"] is True

    # Another mission file: its agents must say ready again; their own estimates stay.
    async with serving(config, pg_database, mission=plan(OTHER)) as served, ClientSession() as http:
        url = served.url
        assert await get(http, f"{url}/agentGo/1") == (200, {"ready": 0})
        assert await get(http, f"{url}/agentsLocal/2") == (
            200,
            {"id": 2, "position": [1.1, 0.9, -0.5]},
        )
        assert (await get(http, f"{url}/goal1/1"))[1]["dt"] == 0.5  # untimed: missions.dt_s


async def stored(dsn: str) -> dict[str, object]:
    conn = await asyncpg.connect(dsn)
    try:
        go = await conn.fetchval("SELECT go FROM mission_state WHERE id = 1")
        rows = await conn.fetch(
            "SELECT agent_id, ready, local_x, local_y, local_theta FROM agent_state"
        )
    finally:
        await conn.close()
    agents = {
        r["agent_id"]: (
            r["ready"],
            None if r["local_x"] is None else (r["local_x"], r["local_y"], r["local_theta"]),
        )
        for r in rows
    }
    return {"go": go, "agents": agents}


async def test_a_database_that_is_away_costs_the_agents_nothing_and_gets_the_state_later(
    tmp_path: Path, pg_database: str
) -> None:
    """The keeper starts without the database, keeps the newest state in memory, and writes it
    once a database answers (here: a store on the real cluster after one that is away)."""
    from arena.app.mission_state import MissionStateKeeper
    from arena.model.backoff import Backoff
    from arena.model.mission import Mission
    from arena.sim.ports import free_port_block
    from arena.store import Store
    from tests.polling import eventually

    away = await Store.open(f"postgresql://127.0.0.1:{free_port_block(1)}/none", tmp_path / "a")
    mission = Mission([1, 2], segment_size=2, dt_s=0.5)
    keeper = MissionStateKeeper(mission, away, Backoff(0.05, 0.1))
    await keeper.start()
    mission.set_ready(1, True)  # nothing waits on the database
    assert mission.is_ready(1) and keeper.writes == 0
    await keeper.stop()  # bounded, and says why in the log
    await away.close()

    store = await Store.open(pg_database, tmp_path / "b")
    try:
        keeper = MissionStateKeeper(mission, store)
        await keeper.start()
        await eventually(lambda: keeper.writes >= 1, 10.0)
        for _ in range(50):  # a burst of changes is a write or a few, not fifty
            mission.set_ready(2, not mission.is_ready(2))
        await keeper.stop()
        assert keeper.writes <= 5, keeper.writes
        assert (await stored(pg_database))["agents"][1] == (True, None)
    finally:
        await store.close()
