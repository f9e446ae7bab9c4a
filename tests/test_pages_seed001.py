"""What seed 001's users notice, in Chromium against the whole server and PostgreSQL: Back on
/register declines the score on the server, and a kiosk with games but no registered score says
so (never "No scores yet" above "Games 1"), leaving round-1-only games out of its statistics."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.game_server_kit import game_arena
from tests.operator_kit import operator_cookie
from tests.pages_kit import PHONE, TV, Pages, play_from_home
from tests.polling import eventually

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(240)]


async def test_back_declines_the_score_and_the_kiosk_says_what_it_has(
    pages: Pages, pg_database: str, tmp_path: Path
) -> None:
    async with game_arena(tmp_path, pg_database, robots=1) as arena:
        base = arena.base_url
        kiosk = await pages.open(f"{base}/highscores", TV)
        await kiosk.wait_for_function("Number(document.body.dataset.pushes) >= 1")
        assert await kiosk.text_content("#empty") == "No games yet. Play one!"
        assert await kiosk.is_visible("#empty")
        pushes = int(await kiosk.evaluate("document.body.dataset.pushes"))

        play = await pages.open(f"{base}/", PHONE)
        await play_from_home(play, base)
        await play.wait_for_function("window.arenaPlayer?.socket.connected", timeout=30_000)
        operator = await arena.browser()
        console = await operator.connect("/operator", cookie=await operator_cookie(base))
        await arena.wait_game(lambda g: len(g["players"]) == 1)
        assert await console.call("start", namespace="/operator") == {"ok": True}
        await arena.wait_game(lambda g: g["state"] == "running")
        assert await console.call("stop", namespace="/operator") == {"ok": True}  # in round 1
        # The page goes to /register 3 s after game over (watched on the page's URL: a wait for
        # the navigation itself can miss one that happened before it began).
        await eventually(lambda: play.url == f"{base}/register", 60.0)
        await play.wait_for_selector("#register:not([hidden])", timeout=30_000)

        # The game is stored, unregistered, and never left round 1.
        await kiosk.wait_for_function(
            f"Number(document.body.dataset.pushes) > {pushes}"
            " && document.getElementById('empty').textContent.startsWith('1 game played')",
            timeout=10_000,
        )
        assert await kiosk.text_content("#empty") == (
            "1 game played, none on the board yet: enter a nickname after your game."
        )
        assert "No scores" not in await kiosk.text_content("body")
        assert await kiosk.text_content("#games") == "0"
        assert await kiosk.text_content("#round-one") == (
            "Not counted: 1 game that ended in round 1."
        )
        await pages.shot(kiosk, "kiosk-nothing-registered")

        # Back tells the server the score is declined, then goes home.
        await play.click("#back")
        await play.wait_for_url(f"{base}/")
        answers = await play.evaluate(
            """async () => {
                const me = await (await fetch('/api/player')).json();
                const again = await fetch('/api/register', {method: 'POST',
                    headers: {'Content-Type': 'application/json'},
                    body: JSON.stringify({nickname: 'late'})});
                return [me.last_game, again.status];
            }"""
        )
        assert answers == [None, 404]  # declined: no nickname for that game, now or later

        assert pages.errors == [] and pages.dialogs == []
