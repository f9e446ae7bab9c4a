"""The operator console's Missions panel in real Chromium against the real missions part: upload
a CSV through the page (a bad one names its row), the agents with their ready state, start and
abort, nothing left when signed out."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from arena.app.keys import BODY_CAPS, BUS, CAMERAS, CONFIG, MISSION, MISSIONS, OPERATOR
from arena.http.operator import setup_operator
from arena.http.state import StateRoutes, setup_state
from arena.http.static import setup_static
from arena.missions.routes import MissionRoutes, setup_mission_routes
from arena.missions.runner import RunState
from tests.missions_kit import arena, facing
from tests.polling import eventually

pytestmark = [pytest.mark.browser, pytest.mark.slow]

PASSWORD = "missions-console-5"
DRAW_TOKEN = "r1-console-link-Qw83nZ5t"


def routes(app) -> None:
    """The console page and the APIs it uses."""
    setup_operator(app, app[OPERATOR])
    setup_state(
        app,
        StateRoutes(
            app[CONFIG], app[BUS], lambda: app.get(CAMERAS, {}), app.get(MISSION), app[OPERATOR]
        ),
    )
    setup_mission_routes(app, MissionRoutes(lambda: app[MISSIONS], app[OPERATOR], app[BODY_CAPS]))
    setup_static(app)


async def upload(page, path: Path) -> None:
    """Choose `path` in the panel's file field and press Upload."""
    await page.set_input_files("#mission-file", str(path))
    await page.click("#mission-upload")


async def test_the_missions_panel_uploads_starts_and_aborts(browser_page, tmp_path: Path) -> None:
    page = browser_page
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    starts = {"r1": facing(0.3, 0.4, (0.4, 0.4)), "r2": facing(0.3, 1.0, (0.4, 1.0))}
    # r3 only uses the microcontroller API and never says it is ready: it holds the start.
    extra = {"r1": {"draw_token": DRAW_TOKEN}}
    async with arena(
        starts, extra_routes=routes, micro=("r3",), password=PASSWORD, robot_extra=extra
    ) as a:
        await page.set_viewport_size({"width": 1440, "height": 1300})
        await page.goto(f"http://127.0.0.1:{a.server.port}/operator")
        await page.wait_for_selector("body[data-ready='true']")
        assert await page.locator("#mission-agents").count() == 0  # nothing before sign-in
        await page.fill("#password", PASSWORD)
        await page.click("#login button[type=submit]")
        await page.wait_for_function(
            "document.getElementById('mission-loaded')?.textContent === 'no mission loaded'"
        )
        assert await page.is_disabled("#mission-start")
        # r1's own drawing link, r2 has none.
        link = page.locator("#draw-links li[data-robot='r1'] a")
        await link.wait_for()
        base = f"http://127.0.0.1:{a.server.port}"
        assert await link.get_attribute("href") == f"{base}/draw#token={DRAW_TOKEN}"
        assert await page.locator("#draw-links li").count() == 1
        # Its QR code, as the page shows it, reads back as the same link.
        qr = page.locator("#draw-links li[data-robot='r1'] img.draw-qr")
        await page.wait_for_function(
            "document.querySelector('#draw-links img.draw-qr')?.naturalWidth > 0"
        )
        png = np.frombuffer(await qr.screenshot(), np.uint8)
        text, _, _ = cv2.QRCodeDetector().detectAndDecode(cv2.imdecode(png, cv2.IMREAD_COLOR))
        assert text == f"{base}/draw#token={DRAW_TOKEN}"
        assert (await page.request.get(f"{base}/api/draw/links/r2.svg")).status == 404

        bad = tmp_path / "goals.csv"
        bad.write_text("agent,x,y\nr1,0.5,0.4\nr1,9,0.4\n")
        await upload(page, bad)
        await page.wait_for_selector("#mission-result[data-ok='false']")
        assert await page.text_content("#mission-result") == (
            "upload goals.csv refused: goals.csv: row 3: point (9, 0.4) is outside the arena"
            " [0, 2] x [0, 1.5] m"
        )
        assert a.missions.plan is None

        good = tmp_path / "two.csv"
        good.write_text("agent,x,y\nr1,0.5,0.4\nr1,1.5,0.4\nr2,0.5,1.0\nr2,1.5,1.0\nr3,1.8,0.2\n")
        await upload(page, good)
        await page.wait_for_function(
            "document.querySelectorAll('#mission-agents tbody tr').length === 3"
        )
        assert await page.text_content("#mission-result") == "loaded two.csv: 3 agents"
        assert await page.text_content("#mission-loaded") == "two.csv · 3 agents"
        cells = await page.eval_on_selector_all(
            "#mission-agents tbody tr",
            "rows => rows.map(r => [...r.cells].map(c => c.textContent))",
        )
        server = {x["robot"]: x["ready"] for x in a.missions.progress()["mission"]["agents"]}
        assert [(c[1], c[2]) for c in cells] == [
            (robot, "ready" if ready else "not ready") for robot, ready in sorted(server.items())
        ]

        await page.click("#mission-start")
        await page.wait_for_function(
            "document.getElementById('mission-state').dataset.state === 'running'"
        )
        assert a.missions.runner.state is RunState.RUNNING
        await page.wait_for_function(  # the driven robots' progress and jobs show
            "[...document.querySelectorAll('#mission-agents tbody tr')].slice(0, 2)"
            ".every(r => r.cells[3].textContent !== '–' && r.cells[5].textContent.includes('/'))"
        )
        await page.wait_for_function(
            "document.getElementById('mission-holding').textContent === 'The start waits for r3.'"
        )
        r3 = page.locator("#mission-agents tr[data-agent='3'] td")
        assert await r3.all_text_contents() == [
            "3",
            "r3",
            "not ready",
            "–",
            "–",
            "–",
            "holding the start",
        ]
        assert await page.is_disabled("#mission-start") and await page.is_disabled(
            "#mission-upload"
        )
        await page.screenshot(path=str(tmp_path / "console-missions.png"), full_page=True)
        await page.click("#mission-pause")
        await page.wait_for_function(
            "document.getElementById('mission-state').textContent"
            " === 'paused: paused by the operator'"
        )
        await page.click("#mission-abort")
        await page.wait_for_function(
            "document.getElementById('mission-state').dataset.state === 'aborted'"
        )
        await eventually(lambda: a.missions.runner.state is RunState.ABORTED, 2.0)
        await page.wait_for_function(
            "document.getElementById('mission-last').textContent.endsWith(': aborted')"
        )

        await page.click("#logout")
        await page.wait_for_selector("#login", state="visible")
        assert await page.locator("#mission-agents").count() == 0
        assert errors == []
