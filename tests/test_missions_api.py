"""The missions REST API on the real server part: operator-only writes, uploads with bad rows,
start / pause / resume / abort, progress, the record and the drawing image."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from aiohttp import ClientSession, CookieJar

from arena.app.keys import BODY_CAPS, BUS, CAMERAS, CONFIG, MISSION, MISSIONS, OPERATOR
from arena.http.operator import setup_operator
from arena.http.state import StateRoutes, setup_state
from arena.missions.routes import MissionRoutes, setup_mission_routes
from arena.missions.runner import RunState
from tests.missions_kit import arena, facing
from tests.polling import eventually

pytestmark = pytest.mark.slow

PASSWORD = "draw-and-go-7"


def routes(app) -> None:
    """The operator session and the routes these tests use."""
    setup_operator(app, app[OPERATOR])
    setup_state(
        app,
        StateRoutes(
            app[CONFIG], app[BUS], lambda: app.get(CAMERAS, {}), app.get(MISSION), app[OPERATOR]
        ),
    )
    setup_mission_routes(app, MissionRoutes(lambda: app[MISSIONS], app[OPERATOR], app[BODY_CAPS]))


async def signed_in(url: str) -> ClientSession:
    """A client session holding the operator's cookie."""
    http = ClientSession(cookie_jar=CookieJar(unsafe=True))  # unsafe: cookies for 127.0.0.1
    answer = await http.post(f"{url}/api/operator/login", json={"password": PASSWORD})
    assert answer.status == 200, await answer.text()
    return http


async def test_writes_need_the_operator_and_bad_files_name_the_row() -> None:
    starts = {"r1": facing(0.3, 0.4, (0.4, 0.4))}
    async with arena(starts, extra_routes=routes, password=PASSWORD) as a:
        url = f"http://127.0.0.1:{a.server.port}"
        async with ClientSession() as anonymous:
            progress = await (await anonymous.get(f"{url}/api/missions")).json()
            assert progress["state"] == "idle" and progress["mission"] is None
            for path in ("/api/missions?name=m.csv", "/api/missions/start", "/api/drawings"):
                answer = await anonymous.post(f"{url}{path}", data=b"agent,x,y\n1,0.5,0.5\n")
                assert answer.status == 403, path
                assert "operator" in (await answer.json())["error"]
            setup = await (await anonymous.get(f"{url}/api/draw")).json()
            assert setup["operator"] is False and setup["robots"] == ["r1"]
        http = await signed_in(url)
        try:
            bad = await http.post(
                f"{url}/api/missions?name=goals.csv", data=b"agent,x,y\n1,0.5,0.5\n1,9,0.5\n"
            )
            assert bad.status == 400
            assert (await bad.json())["error"] == (
                "goals.csv: row 3: point (9, 0.5) is outside the arena [0, 2] x [0, 1.5] m"
            )
            assert (await http.post(f"{url}/api/missions?name=x.exe", data=b"")).status == 400
            good = await http.post(
                f"{url}/api/missions?name=goals.csv", data=b"agent,x,y\nr1,0.5,0.4\nr1,0.7,0.4\n"
            )
            assert (await good.json()) == {
                "loaded": "goals.csv",
                "timed": False,
                "points": {"1": 2},
            }
            assert (await http.post(f"{url}/api/missions/pause")).status == 409
            started = await (await http.post(f"{url}/api/missions/start")).json()
            assert started["state"] == "running" and started["mission"]["source"] == "goals.csv"
            paused = await (await http.post(f"{url}/api/missions/pause")).json()
            assert paused["state"] == "paused" and paused["reason"] == "paused by the operator"
            await eventually(lambda: a.robots["r1"].wheels == (0.0, 0.0), 2.0)
            resumed = await (await http.post(f"{url}/api/missions/resume")).json()
            assert resumed["state"] == "running"
            again = await http.post(
                f"{url}/api/missions?name=goals.csv", data=b"agent,x,y\n1,1,1\n"
            )
            assert again.status == 409  # no new mission while one runs
            aborted = await (await http.post(f"{url}/api/missions/abort")).json()
            assert aborted["state"] == "aborted" and aborted["last_run"]["outcome"] == "aborted"
            record = await (await http.get(f"{url}/api/missions/record")).json()
            assert record["kind"] == "mission" and record["robots"]["r1"]["driven"]
        finally:
            await http.close()


async def test_drawing_over_the_api_is_clipped_drawn_and_imaged() -> None:
    starts = {"r1": facing(0.3, 0.4, (0.4, 0.4))}
    paper = {"paper_m": [0.2, 0.2, 1.2, 1.0]}
    async with arena(starts, missions=paper, extra_routes=routes, password=PASSWORD) as a:
        url = f"http://127.0.0.1:{a.server.port}"
        http = await signed_in(url)
        try:
            for body, reason in [
                ({"strokes": []}, "non-empty list"),
                ({"strokes": [[[0.5, 0.5]]]}, "stroke 1 must be a list of 2"),
                ({"strokes": [[[0.5, 0.5], [0.6, "x"]]]}, "stroke 1 point 2"),
                ({"strokes": [[[1.5, 1.2], [1.6, 1.3]]]}, "no stroke is on the paper"),
                ({"strokes": [[[0.5, 0.5], [0.6, 0.5]]], "robots": ["nobody"]}, "nobody"),
            ]:
                answer = await http.post(f"{url}/api/drawings", json=body)
                assert answer.status in (400, 409) and reason in (await answer.json())["error"]
            answer = await http.post(
                f"{url}/api/drawings", json={"strokes": [[[0.4, 0.4], [0.8, 0.4], [1.4, 0.4]]]}
            )
            body = await answer.json()
            assert answer.status == 200, body
            assert body["outside_points"] == 1  # told: (1.4, 0.4) is beyond the paper
            assert body["clipped"] == [[[0.4, 0.4], [0.8, 0.4], [1.2, 0.4]]]
            runner = a.missions.runner
            await eventually(lambda: runner.state is RunState.DONE, 20.0)
            await eventually(lambda: a.missions.progress()["last_run"]["image"] is not None, 3.0)
            image_url = a.missions.progress()["last_run"]["image"]
            png = await http.get(f"{url}{image_url}")
            assert png.status == 200 and png.content_type == "image/png"
            picture = cv2.imdecode(np.frombuffer(await png.read(), np.uint8), cv2.IMREAD_COLOR)
            b, g, r = picture[..., 0], picture[..., 1], picture[..., 2]
            reds = int(np.count_nonzero((r > 180) & (g < 80) & (b < 80)))
            assert reds > 500  # the driven pen-down path is drawn
            assert (await http.get(f"{url}/api/missions/runs/../../etc.png")).status == 404
        finally:
            await http.close()
