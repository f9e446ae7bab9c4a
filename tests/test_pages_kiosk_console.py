"""The kiosk and the operator console's live panel in real Chromium against the real app and
PostgreSQL (the game flows are in test_pages_live.py)."""

from __future__ import annotations

import re
import uuid
from datetime import UTC, datetime
from pathlib import Path

import cv2
import numpy as np
import pytest
from aiohttp.test_utils import TestServer

from arena.app import build_app
from arena.app.keys import STORE
from arena.config import parse_config
from arena.store import GameResult
from tests.live_kit import live_arena
from tests.operator_kit import PASSWORD
from tests.polling import eventually

pytestmark = pytest.mark.browser


async def test_the_kiosk_shows_one_and_two_players_side_by_side_and_cycles(
    browser_page, pg_database: str, tmp_path: Path
) -> None:
    config = parse_config({"server": {"data_dir": str(tmp_path)}}, tmp_path / "arena.toml")
    app = build_app(config, database_url=pg_database)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    try:
        now = datetime.now(UTC)
        hostile = "<b>Bobby</b>'); DROP"
        more = [
            (name, 100 * i + 30, 1, 3) for i, name in enumerate(("Dee", "Eli", "Fox", "Gus", "Hal"))
        ]
        games = [
            ("Ada", 900, 1, 4),
            (hostile, 1200, 1, 3),
            ("Duo", 700, 2, 2),
            ("Cy", 50, 3, 2),
            ("Quad", 60, 4, 2),
            ("Five", 80, 5, 2),
            *more,
            (None, 10, 1, 1),  # never left round 1: not in the statistics
            (None, 0, 2, 0),
        ]
        for nickname, score, players, rounds in games:
            result = GameResult(id=uuid.uuid4(), started_at=now, ended_at=now, players=players,
                                rounds_reached=rounds, score=score, robots=("r1",) * players)  # fmt: skip
            await app[STORE].record_game(result, nickname=nickname)
        page = browser_page
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        await page.set_viewport_size({"width": 1920, "height": 1080})
        await page.goto(str(server.make_url("/highscores")))
        await page.wait_for_selector("body[data-players='1,2'] #board-1 .all li .name")
        names = await page.eval_on_selector_all(
            "#board-1 .all li", "rows => rows.map(r => [...r.children].map(c => c.textContent))"
        )
        assert names[:2] == [[hostile, "1200"], ["Ada", "900"]] and len(names) == 7
        assert await page.text_content("#board-2 .all .name") == "Duo"
        assert await page.text_content("#board-1 h2") == "1 player"
        assert await page.text_content("#board-2 h2") == "2 players"
        # Side by side on the TV: 1 player on the left, 2 on the right, both whole on screen.
        one = await page.locator("#board-1").bounding_box()
        two = await page.locator("#board-2").bounding_box()
        assert one["x"] + one["width"] <= two["x"] and abs(one["y"] - two["y"]) < 1
        assert two["x"] + two["width"] <= 1920 and max(one["height"], two["height"]) < 1080
        for board in ("#board-1", "#board-2"):
            today = await page.locator(f"{board} .today").bounding_box()
            all_time = await page.locator(f"{board} .all").bounding_box()
            assert today["x"] + today["width"] <= all_time["x"]  # today beside all time
        assert await page.locator("#boards b").count() == 0  # text, never markup
        assert await page.text_content("#games") == "11"  # the two round-1 games left out
        assert await page.text_content("#round-one") == (
            "Not counted: 2 games that ended in round 1."
        )
        assert await page.text_content("#best-score") == "1200"
        assert await page.text_content("#best-round") == "4"
        scroll = await page.evaluate(
            "[document.documentElement.scrollWidth, document.documentElement.scrollHeight]"
        )
        assert scroll == [1920, 1080]
        await page.screenshot(path=str(tmp_path / "kiosk.png"))
        # The other counts come after them, two at a time, and then 1 and 2 again.
        await page.wait_for_selector("body[data-players='3,4']", timeout=15_000)
        assert await page.text_content("#board-3 .all .name") == "Cy"
        assert await page.text_content("#board-4 .all .name") == "Quad"
        await page.screenshot(path=str(tmp_path / "kiosk-3-4.png"))
        await page.wait_for_selector("body[data-players='5']", timeout=15_000)
        await page.wait_for_selector("body[data-players='1,2']", timeout=15_000)
        assert errors == []
    finally:
        await server.close()


async def test_the_console_shows_live_cameras_and_robot_poses(
    browser_page, pg_database: str, tmp_path: Path
) -> None:
    async with live_arena(tmp_path, pg_database) as arena:
        spec, server = arena.spec, arena.server
        page = browser_page
        await page.goto(str(server.make_url("/operator")))
        await page.fill("#password", PASSWORD)
        await page.click("#login button[type=submit]")
        await page.wait_for_function(
            "document.querySelectorAll('#robots tbody tr').length === 2"
            " && [...document.querySelectorAll('#robots tbody tr')]"
            ".every(r => r.cells[4].textContent === 'camera')",
            timeout=20_000,
        )
        rows = await page.eval_on_selector_all(
            "#robots tbody tr", "rows => rows.map(r => [...r.cells].map(c => c.textContent))"
        )
        for cells, truth in zip(rows, spec.robots, strict=True):
            assert cells[0] == truth.name
            assert abs(float(cells[1]) - truth.start.x) < 0.005
            assert abs(float(cells[2]) - truth.start.y) < 0.005
            assert cells[6] == "–"  # no robot has ever connected: no link state yet
        # Camera statistics come twice a second, so they may trail the first poses.
        await page.wait_for_function(
            "document.querySelector('#cameras tbody tr td:nth-child(2)')?.textContent === 'ok'",
            timeout=10_000,
        )
        assert await page.is_hidden("#live-empty")
        frame_cell = "#cameras tbody tr td:nth-child(7)"
        assert await page.text_content(frame_cell) == "origin marker"
        # The overhead camera's picture with the markers drawn, operator only.
        await page.wait_for_function("document.getElementById('preview').naturalWidth > 0")
        response = await page.request.get(
            str(server.make_url("/api/operator/cameras/top/preview.jpg"))
        )
        assert response.status == 200 and response.headers["content-type"] == "image/jpeg"
        image = cv2.imdecode(np.frombuffer(await response.body(), np.uint8), cv2.IMREAD_COLOR)
        assert image is not None and image.shape[1] <= 960
        # The overlay draws the detected markers' outlines in green (0, 200, 0) in BGR.
        green = (image[:, :, 1] > 170) & (image[:, :, 0] < 60) & (image[:, :, 2] < 60)
        assert green.sum() > 100
        missing = await page.request.get(
            str(server.make_url("/api/operator/cameras/nope/preview.jpg"))
        )
        assert missing.status == 404
        await page.click("#logout")
        await page.wait_for_selector("#login:not([hidden])")
        refused = await page.request.get(
            str(server.make_url("/api/operator/cameras/top/preview.jpg"))
        )
        assert refused.status == 403


async def test_the_console_shows_the_camera_frame_and_the_game_plays_on_its_footprint(
    browser_page, pg_database: str, tmp_path: Path
) -> None:
    """world.frame "camera": the robots' markers give the floor; the console shows the frame and
    the floor rectangle the camera sees, and the game's bounds become that rectangle."""
    from arena.app.keys import GAME
    from arena.vision.floor import Floor, footprint

    async with live_arena(tmp_path, pg_database, robots=3, frame="camera") as arena:
        page = browser_page
        await page.goto(str(arena.server.make_url("/operator")))
        await page.fill("#password", PASSWORD)
        await page.click("#login button[type=submit]")
        frame_cell = "#cameras tbody tr td:nth-child(7)"
        await page.wait_for_function(
            f"document.querySelector('{frame_cell}')?.textContent.startsWith('camera: sees x')",
            timeout=30_000,
        )
        text = await page.text_content(frame_cell)
        truth = footprint(
            Floor.of_world(arena.spec.world_to_camera()).world_to_camera(),
            arena.spec.camera_model(),
        )
        assert truth is not None
        x0, x1, y0, y1 = (float(v) for v in re.findall(r"-?\d+\.\d+", text))
        assert np.allclose([x0, y0, x1, y1], truth, atol=0.03), (text, truth)
        # The footprint reaches the game loop as a command on the bus, taken at its next tick.
        loop = arena.app[GAME]

        def game_on_footprint() -> bool:
            b = loop.settings.bounds
            return bool(np.allclose([b.x_min, b.y_min, b.x_max, b.y_max], truth, atol=0.03))

        await eventually(game_on_footprint)
        await page.screenshot(path=str(tmp_path / "console-camera-frame.png"), full_page=True)


async def test_socketio_refuses_other_origins(pg_database: str, tmp_path: Path) -> None:
    import aiohttp

    config = parse_config({"server": {"data_dir": str(tmp_path)}}, tmp_path / "arena.toml")
    server = TestServer(build_app(config, database_url=pg_database), host="127.0.0.1")
    await server.start_server()
    url = str(server.make_url("/socket.io/?EIO=4&transport=websocket"))
    own = f"http://127.0.0.1:{server.port}"
    try:
        async with aiohttp.ClientSession() as http:
            with pytest.raises(aiohttp.WSServerHandshakeError) as refused:
                await http.ws_connect(url, headers={"Origin": "http://evil.example"})
            assert refused.value.status == 400
            async with http.ws_connect(url, headers={"Origin": own}) as ws:
                assert (await ws.receive_str()).startswith("0")  # engine.io open packet
    finally:
        await server.close()
