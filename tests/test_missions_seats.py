"""Missions and players share the robots through the seats: a robot in a run is not given to a
player (who is told why), and a run does not start on a robot a player holds. Against the real
server part: gateway, simulated TCP robots, tracker, the player and mission routes."""

from __future__ import annotations

import pytest
from aiohttp import ClientSession, CookieJar

from arena.app.keys import BODY_CAPS, BUS, CONFIG, MISSIONS, OPERATOR, SEATS, STORE
from arena.http.operator import setup_operator
from arena.http.play import PlayRoutes, setup_play
from arena.missions.routes import MissionRoutes, setup_mission_routes
from tests.missions_kit import arena, facing

pytestmark = pytest.mark.slow

PASSWORD = "seats-and-runs-3"
# r1 drives to its first point and waits there for m1, a microcontroller agent that never says
# it is ready: the run stays running (holding its start) for as long as the test needs.
MISSION = b"agent,x,y\nr1,0.5,0.4\nr1,0.7,0.4\nm1,1.0,1.0\nm1,1.2,1.0\n"
R1_ONLY = b"agent,x,y\nr1,0.5,0.4\nr1,0.7,0.4\n"
STARTS = {"r1": facing(0.3, 0.4, (0.5, 0.4)), "r2": facing(0.3, 1.1, (0.5, 1.1))}
PAPER = {"paper_m": [0.2, 0.2, 1.2, 1.0]}


def routes(app) -> None:
    """The operator session, the player's Start and the mission routes."""
    setup_operator(app, app[OPERATOR])
    setup_play(app, PlayRoutes(app[CONFIG], app[BUS], app[SEATS], lambda: app[STORE], game_on=True))
    setup_mission_routes(app, MissionRoutes(lambda: app[MISSIONS], app[OPERATOR], app[BODY_CAPS]))


def browser() -> ClientSession:
    """A client with its own cookie jar (unsafe: cookies for 127.0.0.1)."""
    return ClientSession(cookie_jar=CookieJar(unsafe=True))


async def operator(url: str) -> ClientSession:
    """A client signed in as the operator."""
    http = browser()
    answer = await http.post(f"{url}/api/operator/login", json={"password": PASSWORD})
    assert answer.status == 200, await answer.text()
    return http


async def start(http: ClientSession, url: str) -> tuple[int, dict]:
    """A player's Start: the status and the JSON answer."""
    answer = await http.post(f"{url}/api/start")
    return answer.status, await answer.json()


async def test_a_robot_in_a_mission_run_is_not_given_to_a_player() -> None:
    async with arena(STARTS, micro=("m1",), extra_routes=routes, password=PASSWORD) as a:
        url = f"http://127.0.0.1:{a.server.port}"
        http = await operator(url)
        first, second = browser(), browser()
        try:
            loaded = await http.post(f"{url}/api/missions?name=goals.csv", data=MISSION)
            assert loaded.status == 200, await loaded.text()
            started = await (await http.post(f"{url}/api/missions/start")).json()
            assert started["state"] == "running" and "m1" in started["holding_start"]
            status, seat = await start(first, url)
            assert status == 200 and seat["robot"] == "r2"  # r1 is the mission's
            status, body = await start(second, url)
            assert status == 409
            assert body["error"] == (
                "no robot free: every robot is taken, offline or not tracked"
                " (r1 is in a mission run)"
            )
            assert (await http.post(f"{url}/api/missions/abort")).status == 200
            status, seat = await start(second, url)
            assert status == 200 and seat["robot"] == "r1"  # free again after the run
        finally:
            for client in (http, first, second):
                await client.close()


async def test_a_run_does_not_start_on_a_robot_a_player_holds() -> None:
    async with arena(STARTS, missions=PAPER, extra_routes=routes, password=PASSWORD) as a:
        url = f"http://127.0.0.1:{a.server.port}"
        http = await operator(url)
        player = browser()
        try:
            status, seat = await start(player, url)
            assert status == 200 and seat["robot"] == "r1"
            held = f"held by a game player: r1 (player {seat['player']})"
            loaded = await http.post(f"{url}/api/missions?name=goals.csv", data=R1_ONLY)
            assert loaded.status == 200, await loaded.text()
            refused = await http.post(f"{url}/api/missions/start")
            assert refused.status == 409 and held in (await refused.json())["error"]
            stroke = {"strokes": [[[0.4, 0.5], [0.8, 0.5]]]}
            refused = await http.post(f"{url}/api/drawings", json={**stroke, "robots": ["r1"]})
            assert refused.status == 409 and held in (await refused.json())["error"]
            assert a.missions.runner.state.value == "idle" and a.robots["r1"].wheels == (0, 0)
            # Without a list the drawing takes every robot seen that no player holds.
            drawing = await http.post(f"{url}/api/drawings", json=stroke)
            assert drawing.status == 200, await drawing.text()
            assert list((await drawing.json())["robots"]) == ["r2"]
            assert (await http.post(f"{url}/api/missions/abort")).status == 200
            assert (await player.post(f"{url}/api/leave")).status == 200
            started = await http.post(f"{url}/api/missions/start")
            assert started.status == 200, await started.text()
            assert (await http.post(f"{url}/api/missions/abort")).status == 200
        finally:
            await http.close()
            await player.close()
