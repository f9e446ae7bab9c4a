"""Every API error, from a route or from aiohttp itself, is JSON {"error": reason} with its status."""

from __future__ import annotations

from pathlib import Path

from aiohttp import web
from aiohttp.test_utils import TestClient, TestServer

from arena.access.auth import HOW_TO_SET, OperatorAuth
from arena.app.keys import BUS, CAMERAS, CONFIG, MISSION, OPERATOR, STORE
from arena.bus import Bus
from arena.http.errors import json_errors
from arena.http.exports import setup_exports
from arena.http.micro import MicroApi, mission_of, setup_micro_api
from arena.http.scores import setup_scores
from arena.http.state import StateRoutes, setup_state
from arena.sim.ports import free_port_block
from arena.store import Store
from tests.robots_kit import make_config


async def test_routes_and_aiohttp_answer_errors_in_one_shape(tmp_path: Path) -> None:
    app = web.Application(middlewares=[json_errors])
    app[CONFIG] = make_config(["a"], pool_size=1)
    app[BUS] = Bus()
    app[CAMERAS] = {}
    app[OPERATOR] = OperatorAuth(None)  # no operator password
    # Nothing listens on this port: the store opens "down" and every read is unavailable.
    app[STORE] = await Store.open(f"postgresql://127.0.0.1:{free_port_block(1)}/none", tmp_path)
    app[MISSION] = mission_of(app[CONFIG])
    setup_micro_api(app, MicroApi(app[CONFIG], app[BUS], app[MISSION], app[OPERATOR]))
    setup_scores(app, lambda: app[STORE])
    setup_state(
        app,
        StateRoutes(
            app[CONFIG], app[BUS], lambda: app.get(CAMERAS, {}), app.get(MISSION), app[OPERATOR]
        ),
    )
    setup_exports(app, app[OPERATOR], lambda: app[STORE])
    cases = [
        ("GET", "/api/highscores?players=1", 503, "database unavailable"),
        ("GET", "/api/highscores?players=0", 400, "players: 0 is outside 1..10"),
        ("POST", "/api/cameras/nope/refresh", 403, HOW_TO_SET),  # no operator password
        ("GET", "/api/games.csv", 403, HOW_TO_SET),
        ("GET", "/agents/7", 404, "unknown agent 7"),
        ("GET", "/api/nothing", 404, "Not Found"),
        ("PUT", "/api/highscores", 405, "Method Not Allowed"),
    ]
    try:
        async with TestClient(TestServer(app)) as client:
            for method, path, status, reason in cases:
                response = await client.request(method, path)
                assert response.status == status, (path, await response.text())
                assert response.content_type == "application/json"
                assert await response.json() == {"error": reason}, path
    finally:
        await app[STORE].close()
