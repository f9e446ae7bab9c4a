"""The landing page in real Chromium against the real app and PostgreSQL."""

from __future__ import annotations

import uuid
from datetime import UTC, datetime
from pathlib import Path

import pytest
from aiohttp.test_utils import TestServer

from arena.app import build_app
from arena.config import parse_config
from arena.keys import STORE
from arena.store import GameResult
from tests.live_kit import live_arena

pytestmark = pytest.mark.browser


async def test_landing_page_shows_health_live_link_and_scores(
    browser_page, pg_database: str, tmp_path: Path
) -> None:
    config = parse_config({"server": {"data_dir": str(tmp_path)}}, tmp_path / "arena.toml")
    app = build_app(config, database_url=pg_database)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    try:
        now = datetime.now(UTC)
        hostile = "<b>Bobby</b>'); DROP"
        for nickname, score in (("Ada", 900), (hostile, 1200)):
            result = GameResult(id=uuid.uuid4(), started_at=now, ended_at=now, players=1,
                                rounds_reached=3, score=score, robots=("r1",))  # fmt: skip
            await app[STORE].record_game(result, nickname=nickname)
        page = browser_page
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        await page.goto(str(server.make_url("/")))
        await page.wait_for_function(
            "document.getElementById('socket-status').textContent === 'connected'"
        )
        assert await page.text_content("#database-status") == "ok"
        await page.wait_for_selector("#scores tbody tr")
        rows = await page.eval_on_selector_all(
            "#scores tbody tr", "rows => rows.map(r => [...r.cells].map(c => c.textContent))"
        )
        assert [(r[1], r[2]) for r in rows] == [(hostile, "1200"), ("Ada", "900")]
        # The nickname is shown as text, never parsed as markup.
        assert await page.locator("#scores b").count() == 0
        await page.select_option("#players", "4")
        await page.wait_for_selector("#scores-empty:not([hidden])")
        assert errors == []
    finally:
        await server.close()


async def test_landing_page_shows_live_cameras_and_robot_poses(
    browser_page, pg_database: str, tmp_path: Path
) -> None:
    async with live_arena(tmp_path, pg_database) as arena:
        spec, server = arena.spec, arena.server
        page = browser_page
        await page.goto(str(server.make_url("/")))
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
            assert cells[5] == "–"  # no robot has ever connected: no link state yet
        # Camera statistics come twice a second, so they may trail the first poses.
        await page.wait_for_function(
            "document.querySelector('#cameras tbody tr td:nth-child(2)')?.textContent === 'ok'",
            timeout=10_000,
        )
        assert await page.is_hidden("#live-empty")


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
