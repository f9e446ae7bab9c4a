"""Hiding a nickname and resetting a board from the console, confirmed, seen on the kiosk at once
(real Chromium, the real app, PostgreSQL); the routes refuse anyone but the operator."""

from __future__ import annotations

import uuid
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
from aiohttp import ClientSession

from arena.app.keys import STORE
from arena.store import GameResult
from tests.http_kit import served_config, serving
from tests.operator_kit import PASSWORD, operator_cookie
from tests.pages_kit import LAPTOP, TV, Pages


async def _record(app, nickname: str, score: int, players: int = 1, ago_s: float = 5) -> None:
    ended = datetime.now(UTC) - timedelta(seconds=ago_s)
    result = GameResult(uuid.uuid4(), ended - timedelta(minutes=2), ended, players, 2, score,
                        ("r1",) * players)  # fmt: skip
    await app[STORE].record_game(result, nickname)


async def test_board_routes_are_for_the_operator_and_check_their_bodies(
    tmp_path: Path, pg_database: str
) -> None:
    async with serving(served_config(tmp_path), pg_database) as served, ClientSession() as http:
        base = f"{served.url}/api/operator/boards"
        for method, path in [("GET", ""), ("POST", "/hide"), ("POST", "/show"), ("POST", "/reset")]:
            async with http.request(method, base + path, json={"players": None}) as response:
                assert response.status == 403, path
        cookie = {"Cookie": await operator_cookie(served.url)}
        for path, body, error in [
            ("/hide", {"nickname": ""}, "nickname is empty"),
            ("/hide", {"name": "x"}, 'body must be {"nickname": ...}'),
            ("/hide", ["x"], 'body must be {"nickname": ...}'),
            ("/reset", {"players": 11}, "players must be 1-10"),
            ("/reset", {"players": "2"}, "players must be 1-10"),
        ]:
            async with http.post(base + path, json=body, headers=cookie) as response:
                assert response.status == 400, (path, body)
                assert (await response.json())["error"].startswith(error), (path, body)
        async with http.post(base + "/hide", json={"nickname": "Zed"}, headers=cookie) as r:
            assert await r.json() == {"ok": True, "changed": True}
        async with http.get(base, headers=cookie) as r:
            state = await r.json()
        assert [h["nickname"] for h in state["hidden"]] == ["Zed"]
        (line,) = state["log"]
        assert line["action"] == "hide" and line["by_whom"].startswith("operator at 127.0.0.1")


@pytest.mark.browser
async def test_the_console_hides_a_name_and_resets_a_board_after_confirming(
    pages: Pages, tmp_path: Path, pg_database: str
) -> None:
    async with serving(served_config(tmp_path), pg_database) as served:
        for nickname, score in [("Rude", 900), ("Ada", 500), ("Bo", 300)]:
            await _record(served.app, nickname, score)
        await _record(served.app, "Duo", 700, players=2)
        kiosk = await pages.open(f"{served.url}/highscores", TV)
        await kiosk.wait_for_selector("body[data-players='1,2'] #board-1 .all li[data-id] .name")
        console = await pages.open(f"{served.url}/operator", LAPTOP)
        await console.fill("#password", PASSWORD)
        await console.click("#login button[type=submit]")
        rude = console.locator("#board-names li[data-nickname='Rude'] button")
        await rude.wait_for()
        # Cancelled: nothing happens.
        await rude.click()
        await console.wait_for_selector("#confirm[open]")
        assert "Hide “Rude” from every board?" in (await console.text_content("#confirm-text"))
        await console.click("#confirm-cancel")
        assert await console.locator("#hidden-names tr[data-nickname]").count() == 0
        assert await console.text_content("#board-log") == ""
        # Confirmed: off the kiosk at once (its push), into the hidden list with who did it.
        pushes = int(await kiosk.evaluate("document.body.dataset.pushes"))
        await rude.click()
        await console.click("#confirm-ok")
        await kiosk.wait_for_function(
            f"Number(document.body.dataset.pushes) > {pushes}"
            " && [...document.querySelectorAll("
            "'#board-1 .all .name')].map(n => n.textContent).join() === 'Ada,Bo'",
            timeout=30_000,
        )
        await console.wait_for_selector("#hidden-names tr[data-nickname='Rude']")
        assert "operator at 127.0.0.1" in await console.text_content("#hidden-names")
        await console.wait_for_selector("#board-names li[data-nickname='Ada']")
        assert await console.locator("#board-names li[data-nickname='Rude']").count() == 0
        # Reset the 1-player board: it is empty beside the 2-player one.
        await console.select_option("#reset-players", "1")
        await console.click("#reset-form button[type=submit]")
        await console.wait_for_selector("#confirm[open]")
        assert "Reset the 1-player board?" in await console.text_content("#confirm-text")
        await pages.shot(console, "console-confirm")
        await console.click("#confirm-ok")
        await kiosk.wait_for_function(
            "document.querySelector('#board-1 .all li.none')?.textContent === 'None registered yet'"
        )
        assert await kiosk.text_content("#board-2 .all .name") == "Duo"
        await console.wait_for_function(
            "document.getElementById('board-log').textContent.includes('reset the 1-player board')"
        )
        await pages.shot(console, "console-boards")
        assert pages.errors == [] and pages.dialogs == []
