"""The pages in Chromium against the real server on loopback with simulated robots: a player starts
from the home page, drives with the keys, is killed, registers a nickname and sees it on the kiosk
(another browser context) within a second; the operator console refuses a wrong password, and its
emergency stop stops every robot."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import numpy as np
import pytest

from arena.app.keys import SEATS
from arena.model.types import wrap_angle
from tests.game_server_kit import ROBOT_CAMERA_SHADES, game_arena
from tests.operator_kit import PASSWORD
from tests.pages_kit import LAPTOP, PHONE, PLAYER, TV, Pages, play_from_home
from tests.polling import eventually
from tests.view_kit import grab_view

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(240)]

HOSTILE = "<svg onload=alert(1)>"  # 21 characters; the classic <img src=x onerror=alert(1)> has 28


async def test_a_player_from_home_to_the_kiosk(
    pages: Pages, pg_database: str, tmp_path: Path
) -> None:
    # A second player (r2, a Python client) holds the lobby until the test lets the game start,
    # so nothing before the start races the zombies; the long countdown never runs out.
    async with game_arena(
        tmp_path, pg_database, robots=2, lives=1, countdown_s=600.0, robot_camera=True
    ) as arena:
        base = arena.base_url
        sim = arena.robots["r1"]
        kiosk = await pages.open(f"{base}/highscores", TV)
        await kiosk.wait_for_function("document.body.dataset.pushes >= 1")
        assert await kiosk.is_visible("#empty")

        home = await pages.open(f"{base}/", PHONE)
        await home.wait_for_selector("#start:not([disabled])")
        assert await home.text_content("#game-title") == "Waiting for players"
        await pages.shot(home, "home")
        await home.click("#start")
        await home.wait_for_selector("#ready-step:not([hidden])")
        assert await home.text_content("#message") == "Robot r1 is yours."
        await pages.shot(home, "home-ready")
        seat = arena.live.app[SEATS].of_robot("r1")
        assert seat is not None
        other = await arena.browser()
        assert (await other.start())["robot"] == "r2"
        await other.connect("/game")
        await other.wait("welcome")

        # The ready step leads to /play, which says ready; the game waits for the other player.
        await home.set_viewport_size(PLAYER)
        await home.click("#ready")
        await home.wait_for_url(f"{base}/play")
        play = home
        await arena.wait_game(lambda g: g["state"] == "countdown", timeout_s=15)
        # The robot's video (through the relay) updates: frames keep arriving and are drawn.
        await play.wait_for_function("window.arenaPlayer.player.view.stats.arrivalMs.n >= 3")
        seen = await play.evaluate("arenaPlayer.player.view.stats.arrivalMs.n")
        await play.wait_for_function(f"arenaPlayer.player.view.stats.arrivalMs.n > {seen}")
        # What is drawn is the camera's picture at its brightness (read back from the canvas), not
        # the dark fill of a view without a frame: r1's camera has no calibration, so its video is
        # shown through an assumed pinhole, and the page says so.
        levels = set()
        for _ in range(5):
            drawn = (await grab_view(play, part=(0.25, 0.25, 0.75, 0.75))).drawn  # the middle
            level = float(np.median(drawn))
            assert min(abs(level - shade) for shade in ROBOT_CAMERA_SHADES) <= 6, level
            levels.add(min(ROBOT_CAMERA_SHADES, key=lambda shade: abs(level - shade)))
        assert len(levels) >= 2, levels  # the picture changes with the camera's frames
        note = play.locator(".hud-note")
        assert await note.text_content() == "Camera not calibrated: the game is drawn approximately"
        assert await note.get_attribute("title") == "robot r1 has no camera_calibration"

        # Keys arrive at the simulated robot as drive commands (forward: both wheels ahead).
        pressed = time.monotonic()
        await play.keyboard.down("KeyW")
        forward = await eventually(
            lambda: [c for c in sim.commands if c.received_at > pressed and c.left > 0 < c.right],
            timeout_s=20,
        )
        await play.keyboard.up("KeyW")
        assert forward[0].left == forward[0].right
        await pages.shot(play, "play")

        # The other player is ready too: the game runs. A reload mid-game keeps the robot (the
        # same seat, the same player id).
        await other.clients[0].call("ready", namespace="/game")
        await arena.wait_game(lambda g: g["state"] == "running", timeout_s=15)
        await play.reload()
        await play.wait_for_function("window.arenaPlayer?.socket.connected")
        assert arena.live.app[SEATS].of_robot("r1") is seat
        assert (await arena.game())["state"] == "running"
        # The reloaded page drives the robot: it turns on the spot (A: left wheel back, right ahead).
        before = sim.pose_at[1]
        pressed = time.monotonic()
        await play.keyboard.down("KeyA")
        await eventually(
            lambda: (
                abs(wrap_angle(sim.pose_at[1].yaw - before.yaw)) > 0.2
                and any(c.received_at > pressed and c.left < 0 < c.right for c in sim.commands)
            ),
            timeout_s=20,
        )
        await play.keyboard.up("KeyA")
        await eventually(lambda: sim.wheels == (0.0, 0.0), timeout_s=20)  # released: it stops

        # The zombies get the robots (one life each; r2 stands still): game over, then the page goes to /register.
        await arena.wait_game(lambda g: g["state"] == "over", timeout_s=120)
        await play.wait_for_url(f"{base}/register", timeout=10_000)
        register = play
        await register.set_viewport_size(PHONE)
        await register.wait_for_selector("#register:not([hidden])")
        score = (await arena.game())["score"]
        assert await register.text_content("#score") == str(score)

        # Refusals say why: too long (the classic XSS probe is 28 characters), control characters.
        await register.fill("#nickname", "<img src=x onerror=alert(1)>")
        await register.click("#submit")
        assert "28 characters is too long" in await register.text_content("#error")
        await register.fill("#nickname", "bell\u0007")
        await register.click("#submit")
        assert "U+0007" in await register.text_content("#error")
        await pages.shot(register, "register-refused")

        await register.fill("#nickname", f"  {HOSTILE}  ")
        pushes = int(await kiosk.evaluate("document.body.dataset.pushes"))
        await register.click("#submit")
        submitted = time.monotonic()
        # The kiosk shows it within a second, as text.
        await kiosk.wait_for_function(
            f"document.body.dataset.pushes > {pushes} && [...document.querySelectorAll"
            f"('#board-2 .today .name')].some(n => n.textContent === {HOSTILE!r})",
            timeout=1000,
        )
        assert time.monotonic() - submitted < 1.0
        # Submit goes home, as the seed's page did (by now the navigation may be over).
        await eventually(lambda: register.url == f"{base}/", timeout_s=10)
        assert await kiosk.locator("#boards svg").count() == 0
        assert await kiosk.get_attribute("body", "data-players") == "1,2"
        # A game that never left round 1 is left out of the statistics, and the kiosk says so.
        rounds = (await arena.game())["round"]
        assert await kiosk.text_content("#games") == ("1" if rounds > 1 else "0")
        if rounds <= 1:
            assert await kiosk.text_content("#round-one") == (
                "Not counted: 1 game that ended in round 1."
            )
        else:
            assert await kiosk.text_content("#best-score") == str(score)
        scroll = await kiosk.evaluate(
            "[document.documentElement.scrollWidth, document.documentElement.scrollHeight]"
        )
        assert scroll == [1920, 1080]  # nothing scrolls on the TV
        await pages.shot(kiosk, "kiosk")
        await pages.shot(register, "home-after-register")

        # A second submit for the same game is refused, by the page and by the server.
        await register.goto(f"{base}/register")
        await register.wait_for_selector("#done:not([hidden])")
        assert await register.text_content("#done") == "This game is already on the board."
        assert await register.is_hidden("#register")
        again = await register.evaluate(
            "fetch('/api/register', {method: 'POST', headers: {'Content-Type':"
            " 'application/json'}, body: JSON.stringify({nickname: 'again'})})"
            ".then(async r => [r.status, (await r.json()).error])"
        )
        assert again == [409, "this game already has its nickname"]
        await register.click("#back")
        await register.wait_for_url(f"{base}/")
        assert pages.dialogs == [] and pages.errors == []


async def test_the_player_page_says_when_its_camera_goes_and_comes_back(
    pages: Pages, pg_database: str, tmp_path: Path
) -> None:
    # The page says ready by itself, so the game runs: with many lives it lasts the whole test.
    async with game_arena(tmp_path, pg_database, robots=1, lives=9, robot_camera=True) as arena:
        camera = arena.robot_camera
        assert camera is not None
        play = await pages.open(f"{arena.base_url}/", PHONE)
        await play_from_home(play, arena.base_url)
        await play.wait_for_function("window.arenaPlayer.player.view.stats.arrivalMs.n >= 2")
        assert await play.is_hidden(".hud-status"), await play.text_content(".hud-status")

        # The phone goes away: the relay says so (`video` offline), the page in words.
        port = camera.port
        await camera.stop()
        status = play.locator(".hud-status")
        await status.filter(has_text="Robot camera lost").wait_for(timeout=10_000)
        assert await play.text_content(".hud-status > div") == "Robot camera lost: reconnecting…"
        # Why, in a smaller line, in plain words (the stream ended, then refused connects), not
        # the exception's text the console shows.
        await play.wait_for_function("document.querySelector('.hud-detail').textContent !== ''")
        detail = await play.text_content(".hud-detail")
        assert detail.startswith("the phone") and "<" not in detail and "Error" not in detail
        await pages.shot(play, "play-camera-lost")

        # It comes back on the same address: "back", and frames are drawn again.
        drawn = await play.evaluate("arenaPlayer.player.view.stats.arrivalMs.n")
        await camera.start(port)
        await status.filter(has_text="Robot camera back").wait_for(timeout=20_000)
        await play.wait_for_function(f"arenaPlayer.player.view.stats.arrivalMs.n > {drawn}")
        await pages.shot(play, "play-camera-back")
        await play.wait_for_selector(".hud-status", state="hidden", timeout=10_000)
        assert pages.errors == []


async def test_the_operator_console(pages: Pages, pg_database: str, tmp_path: Path) -> None:
    async with game_arena(tmp_path, pg_database, robots=2) as arena:
        base = arena.base_url
        console = await pages.open(f"{base}/operator", LAPTOP)
        await console.wait_for_selector("#login:not([hidden])")
        await console.fill("#password", "not the password")
        await console.click("#login button[type=submit]")
        await console.wait_for_selector("#login-error:has-text('wrong password')")
        # Signed out, nothing operator-only is on the page (the console is not even in the DOM).
        assert await console.evaluate("document.getElementById('console').children.length") == 0
        assert await console.locator("#map, #robots, #act-emergency").count() == 0
        assert (
            await console.request.get(f"{base}/api/operator/cameras/top/preview.jpg")
        ).status == 403

        await console.fill("#password", PASSWORD)
        await console.click("#login button[type=submit]")
        await console.wait_for_selector("#console:not([hidden])")
        await console.wait_for_function(
            "document.querySelectorAll('#robots tbody tr').length === 2"
            " && [...document.querySelectorAll('#robots tbody tr')]"
            ".every(r => r.cells[6].textContent === 'connected')",
            timeout=10_000,
        )
        await console.wait_for_function(
            "document.querySelector('#cameras tbody tr td:nth-child(2)')?.textContent === 'ok'",
            timeout=10_000,
        )
        await console.wait_for_function("document.getElementById('preview').naturalWidth > 0")

        # Two players drive their robots; the console's emergency stop stops every one.
        players = [await arena.browser() for _ in range(2)]
        for player in players:
            await player.start()
            await player.connect("/game")
            await player.wait("welcome")
        await console.wait_for_function(
            "document.querySelectorAll('#players tbody tr').length === 2"
        )

        async def drive_all() -> None:
            for player in players:
                await player.clients[0].call("drive", {"left": 3, "right": 3}, namespace="/game")

        await drive_all()
        await eventually(lambda: all(s.wheels == (3.0, 3.0) for s in arena.robots.values()))
        stops = {name: sim.stops for name, sim in arena.robots.items()}
        await pages.shot(console, "operator")
        await console.click("#act-emergency")
        await console.wait_for_selector("#action-result:has-text('2 robots stopped')")
        await eventually(
            lambda: all(
                s.wheels == (0.0, 0.0) and s.stops > stops[n] for n, s in arena.robots.items()
            ),
            timeout_s=20,
        )
        refused = (
            await players[0].clients[0].call("drive", {"left": 3, "right": 3}, namespace="/game")
        )
        assert refused["ok"] is False
        await asyncio.sleep(0.3)
        assert all(s.wheels == (0.0, 0.0) for s in arena.robots.values())
        await console.click("#act-resume")
        await console.wait_for_selector("#action-result:has-text('resume: done')")
        await drive_all()

        # The game's buttons.
        await console.fill("#countdown", "5")
        await console.click("#countdown-form button[type=submit]")
        await console.wait_for_selector("#action-result:has-text('countdown: done')")
        await console.select_option("#difficulty", "hard")
        await console.click("#difficulty-form button[type=submit]")
        await console.wait_for_selector("#action-result:has-text('difficulty: done')")
        await console.click("#act-start")
        await console.wait_for_selector("#game-state[data-state='running']")
        await console.click("[data-id='kick-r2']")
        await players[1].wait("released", lambda m: m["reason"] == "kicked")
        await console.wait_for_function(
            "[...document.querySelectorAll('#players tbody tr')].some(r => r.cells[1].textContent"
            " === 'r2' && r.cells[2].textContent === '–' && r.cells[8].textContent.startsWith('out'))"
        )
        await console.click("#act-stop")
        await console.wait_for_selector("#action-result:has-text('stop: done')")
        await arena.wait_game(lambda g: g["state"] == "over")
        # The console follows (over, or already the next lobby: a seated player waits for it).
        await console.wait_for_selector(
            "#game-state[data-state='over'], #game-state[data-state='lobby']"
        )
        await pages.shot(console, "operator-over")

        await console.click("#logout")
        await console.wait_for_selector("#login:not([hidden])")
        assert await console.locator("#map, #robots, #act-emergency").count() == 0
        assert pages.errors == []
