"""A robot's drawing token: the person at the robot draws and quits with it alone, without the
operator password; a wrong token or another robot's is refused."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
from aiohttp import ClientSession

from arena.app.keys import BODY_CAPS, BUS, CAMERAS, CONFIG, MISSION, MISSIONS, OPERATOR
from arena.config import ConfigError, parse_config
from arena.http.operator import setup_operator
from arena.http.state import StateRoutes, setup_state
from arena.missions.routes import MissionRoutes, setup_mission_routes
from arena.missions.runner import RunState
from tests.missions_kit import arena, facing
from tests.polling import eventually
from tests.robots_kit import robot_table
from tests.test_missions_api import PASSWORD, signed_in

pytestmark = pytest.mark.slow

TOKENS = {"r1": "r1-pen-9fK2xQ7wLm3v", "r2": "r2-pen-Hs82kdPq0aZ4"}
STROKE = {"strokes": [[[0.4, 0.4], [0.8, 0.4], [0.8, 0.7]]]}


def routes(app) -> None:
    setup_operator(app, app[OPERATOR])
    setup_state(
        app,
        StateRoutes(
            app[CONFIG], app[BUS], lambda: app.get(CAMERAS, {}), app.get(MISSION), app[OPERATOR]
        ),
    )
    setup_mission_routes(app, MissionRoutes(lambda: app[MISSIONS], app[OPERATOR], app[BODY_CAPS]))


def token_of(robot: str) -> dict[str, str]:
    return {"X-Draw-Token": TOKENS[robot]}


async def test_each_token_draws_and_quits_its_own_robot_only(caplog) -> None:
    caplog.set_level(logging.DEBUG)
    starts = {"r1": facing(0.3, 0.4, (0.4, 0.4)), "r2": facing(1.5, 1.0, (1.4, 1.0))}
    extra = {name: {"draw_token": token} for name, token in TOKENS.items()}
    async with arena(starts, extra_routes=routes, password=PASSWORD, robot_extra=extra) as a:
        url = f"http://127.0.0.1:{a.server.port}"
        runner = a.missions.runner
        async with ClientSession() as http:
            setup = await (await http.get(f"{url}/api/draw", headers=token_of("r1"))).json()
            assert setup["drawer"] == "r1" and setup["robots"] == ["r1"]
            assert setup["operator"] is False
            for headers in ({"X-Draw-Token": "not-a-robots-token-xx"}, {"X-Draw-Token": ""}):
                for method, path in (("GET", "/api/draw"), ("POST", "/api/drawings")):
                    answer = await http.request(
                        method, f"{url}{path}", json=STROKE, headers=headers
                    )
                    assert answer.status == 403, (method, path)
                    assert "not valid for any robot" in (await answer.json())["error"]
            # r2's token cannot draw with r1, nor with both.
            for robots in (["r1"], ["r1", "r2"]):
                answer = await http.post(
                    f"{url}/api/drawings", json={**STROKE, "robots": robots}, headers=token_of("r2")
                )
                assert answer.status == 403
                assert (await answer.json())["error"] == "this drawing link draws with r2 only"
            assert runner.state is RunState.IDLE
            answer = await http.post(f"{url}/api/drawings", json=STROKE, headers=token_of("r1"))
            assert answer.status == 200, await answer.text()
            assert list((await answer.json())["robots"]) == ["r1"]  # r1 alone, though r2 is seen
            assert runner.state is RunState.RUNNING and runner.active_robots() == {"r1"}
            await eventually(lambda: any(down for _, _, down in a.robots["r1"].trace), 20.0)
            # r2's token does not stop r1's drawing (the quit only stops r2, which is idle).
            stops_r1 = a.robots["r1"].stops
            answer = await http.post(f"{url}/api/draw/quit", headers=token_of("r2"))
            assert answer.status == 200 and runner.state is RunState.RUNNING
            assert a.robots["r1"].stops == stops_r1
            # Quit with r1's token: the run ends and r1 is told to stop at once, pen up.
            answer = await http.post(f"{url}/api/draw/quit", headers=token_of("r1"))
            assert answer.status == 200
            progress = await answer.json()
            assert progress["state"] == "aborted" and progress["reason"] == "quit at r1"
            await eventually(lambda: a.robots["r1"].stops > stops_r1, 2.0)
            await eventually(lambda: not a.robots["r1"].pen_down, 2.0)
            # Nobody without a token quits; the links are the operator's.
            assert (await http.post(f"{url}/api/draw/quit")).status == 403
            assert (await http.get(f"{url}/api/draw/links")).status == 403
            assert (await http.get(f"{url}/api/draw/links/r1.svg")).status == 403
        operator = await signed_in(url)
        try:
            links = await (await operator.get(f"{url}/api/draw/links")).json()
            assert links == {"links": {r: f"/draw#token={t}" for r, t in TOKENS.items()}}
            qr = await operator.get(f"{url}/api/draw/links/r1.svg")
            assert qr.status == 200 and qr.content_type == "image/svg+xml"
            assert qr.headers["Cache-Control"] == "no-store"
            assert (await operator.get(f"{url}/api/draw/links/nobody.svg")).status == 404
            # A run the operator starts with both robots is not r1's to stop.
            answer = await operator.post(f"{url}/api/drawings", json=STROKE)
            assert answer.status == 200, await answer.text()
            assert runner.active_robots() == {"r1", "r2"}
            async with ClientSession() as http:
                answer = await http.post(f"{url}/api/draw/quit", headers=token_of("r1"))
            assert answer.status == 403
            assert "only the operator can stop it" in (await answer.json())["error"]
            assert runner.state is RunState.RUNNING
            await operator.post(f"{url}/api/missions/abort")
        finally:
            await operator.close()
    logged = "\n".join(r.getMessage() for r in caplog.records)
    assert not any(token in logged for token in TOKENS.values())


def test_draw_tokens_are_long_and_each_robots_own() -> None:
    def parse(*tokens: str):
        robots = [robot_table(f"r{i}", 4 + i, draw_token=t) for i, t in enumerate(tokens)]
        return parse_config({"robots": robots}, Path("test.toml"))

    assert parse("a" * 16).robots[0].draw_token == "a" * 16
    assert "a" * 16 not in repr(parse("a" * 16))
    with pytest.raises(ConfigError, match=r"robots\[0\]\.draw_token: must be 16-256 characters"):
        parse("short")
    with pytest.raises(ConfigError, match=r"robots\[1\]\.draw_token: is the same as robots\[0\]"):
        parse("b" * 16, "b" * 16)
    with pytest.raises(ConfigError, match="printable ASCII without spaces") as err:
        parse("with spaces in it ok")
    assert "with spaces" not in str(err.value)  # the secret is not echoed
