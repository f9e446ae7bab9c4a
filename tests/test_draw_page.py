"""`/draw` in Chromium: draw a stroke with the mouse, press Done, and the simulated robot traces it
(pen down) within 1 cm; a stroke beyond the paper is clipped and the user told."""

from __future__ import annotations

import itertools
import math

import pytest

from arena.app.keys import BODY_CAPS, BUS, CAMERAS, CONFIG, MISSION, MISSIONS, OPERATOR
from arena.http.operator import setup_operator
from arena.http.state import StateRoutes, setup_state
from arena.http.static import setup_static
from arena.missions.routes import MissionRoutes, setup_mission_routes
from arena.missions.runner import RunState
from arena.model.paths import polyline
from tests.missions_kit import arena, facing
from tests.polling import eventually

pytestmark = [pytest.mark.browser, pytest.mark.slow]

PASSWORD = "pen-down-42"
PAPER = [0.2, 0.2, 1.2, 1.0]


def routes(app) -> None:
    """Pages and APIs the drawing page uses."""
    setup_operator(app, app[OPERATOR])
    setup_state(
        app,
        StateRoutes(
            app[CONFIG], app[BUS], lambda: app.get(CAMERAS, {}), app.get(MISSION), app[OPERATOR]
        ),
    )
    setup_mission_routes(app, MissionRoutes(lambda: app[MISSIONS], app[OPERATOR], app[BODY_CAPS]))
    setup_static(app)


async def to_screen(page, x: float, y: float) -> tuple[float, float]:
    """Where world point (x, y) is on the screen, by the page's own view of the canvas."""
    return tuple(
        await page.evaluate(
            """async ([x, y]) => {
                const g = await import('/static/draw/geometry.js');
                const setup = await (await fetch('/api/draw')).json();
                const canvas = document.getElementById('canvas');
                const view = g.makeView(setup.area || setup.paper, canvas.width, canvas.height);
                const [px, py] = view.toCanvas(x, y);
                const rect = canvas.getBoundingClientRect();
                return [rect.left + px * rect.width / canvas.width,
                        rect.top + py * rect.height / canvas.height];
            }""",
            [x, y],
        )
    )


async def drag(page, points: list[tuple[float, float]]) -> None:
    """Draw one stroke through world points with the mouse, in small steps."""
    sx, sy = await to_screen(page, *points[0])
    await page.mouse.move(sx, sy)
    await page.mouse.down()
    for (x0, y0), (x1, y1) in itertools.pairwise(points):
        steps = max(2, int(math.dist((x0, y0), (x1, y1)) / 0.01))
        for k in range(1, steps + 1):
            f = k / steps
            await page.mouse.move(*(await to_screen(page, x0 + f * (x1 - x0), y0 + f * (y1 - y0))))
    await page.mouse.up()


async def test_a_drawn_stroke_is_traced_by_the_simulated_robot_within_1cm(
    browser_page,
) -> None:
    page = browser_page
    starts = {"r1": facing(0.3, 0.35, (0.4, 0.5))}
    async with arena(
        starts, missions={"paper_m": PAPER}, extra_routes=routes, password=PASSWORD
    ) as a:
        url = f"http://127.0.0.1:{a.server.port}"
        login = await page.request.post(f"{url}/api/operator/login", data={"password": PASSWORD})
        assert login.ok
        await page.goto(f"{url}/draw")
        await page.wait_for_function(
            "document.getElementById('robots').textContent.includes('r1')", timeout=60_000
        )
        assert await page.locator("#operator-note").is_hidden()
        stroke = [(0.4, 0.5), (0.7, 0.5), (0.7, 0.7)]
        await drag(page, stroke)
        await drag(page, [(1.0, 0.9), (1.35, 0.9)])  # runs off the paper at x = 1.2
        await page.wait_for_function(
            "document.getElementById('message').textContent.includes('beyond the paper')",
            timeout=60_000,
        )
        await page.click("#done")
        await page.wait_for_function(
            "document.getElementById('message').textContent.startsWith('Drawing 2 stroke')",
            timeout=60_000,
        )
        assert "were clipped" in await page.text_content("#message")
        runner = a.missions.runner
        await eventually(lambda: runner.state is RunState.DONE, 40.0)
        await page.wait_for_selector("#result-image", state="visible", timeout=10_000)
        await page.wait_for_function(
            "document.getElementById('result-image').naturalWidth > 0", timeout=10_000
        )
        assert "every stroke is drawn" in await page.text_content("#message")
        sent = runner.program.strokes
        drawn = [(x, y) for x, y, down in a.robots["r1"].trace if down]
        assert len(drawn) > 50
        for planned in sent:  # each stroke as the page drew it, clipped to the paper
            line = polyline(planned)
            near = [p for p in drawn if line.distance(*p) < 0.01]
            assert math.dist(near[0], planned[0]) < 0.01 or math.dist(near[-1], planned[0]) < 0.01
        assert max(min(polyline(s).distance(*p) for s in sent) for p in drawn) < 0.01
        first = polyline(sent[0])
        assert all(first.distance(*p) < 0.005 for p in stroke)  # the mouse stroke, as intended
        assert max(x for s in sent for x, _ in s) <= PAPER[2]


DRAW_TOKEN = "r1-at-the-robot-3vQ9xL2p"


async def test_the_robots_own_link_draws_and_quits_without_the_password(
    browser_page, tmp_path
) -> None:
    page = browser_page
    starts = {"r1": facing(0.3, 0.35, (0.4, 0.5)), "r2": facing(1.0, 0.8, (0.9, 0.8))}
    extra = {"r1": {"draw_token": DRAW_TOKEN}, "r2": {"draw_token": "r2-its-own-token-8Jw3"}}
    async with arena(
        starts,
        missions={"paper_m": PAPER},
        extra_routes=routes,
        password=PASSWORD,
        robot_extra=extra,
    ) as a:
        url = f"http://127.0.0.1:{a.server.port}"
        # A wrong token: the page says so and offers nothing to press.
        await page.goto(f"{url}/draw#token=someone-elses-guess-123")
        await page.wait_for_function(
            "document.getElementById('message').textContent.includes('Cannot draw here')",
            timeout=60_000,
        )
        assert "not valid for any robot" in await page.text_content("#message")
        assert await page.locator("#done").is_disabled()
        # The robot's own link (no operator session in this browser).
        await page.goto("about:blank")
        await page.goto(f"{url}/draw#token={DRAW_TOKEN}")
        await page.wait_for_function(
            "document.getElementById('robots').textContent === 'robot: r1'", timeout=60_000
        )
        assert await page.locator("#operator-note").is_hidden()
        await drag(page, [(0.4, 0.5), (0.9, 0.5), (0.9, 0.8)])
        await page.click("#done")
        await page.wait_for_function(
            "document.getElementById('message').textContent.startsWith('Drawing 1 stroke')",
            timeout=60_000,
        )
        assert "(r1: 1)" in await page.text_content("#message")
        runner = a.missions.runner
        assert runner.active_robots() == {"r1"}
        await eventually(lambda: any(down for _, _, down in a.robots["r1"].trace), 30.0)
        await page.screenshot(path=str(tmp_path / "draw-robot-link.png"))
        stops = a.robots["r1"].stops
        await page.click("#quit")
        await eventually(lambda: runner.state is RunState.ABORTED, 5.0)
        await eventually(lambda: a.robots["r1"].stops > stops, 5.0)
        assert not a.robots["r1"].pen_down
        assert runner.reason == "quit at r1"
        await page.wait_for_function(
            "document.getElementById('message').textContent.includes('quit at r1')"
            " || document.getElementById('message').textContent.includes('Stopped r1')",
            timeout=10_000,
        )
        assert page.url.endswith(f"/draw#token={DRAW_TOKEN}")  # stays for the next drawing
        # Clear works for the person at the robot once it has stopped.
        await page.click("#clear")
        assert await page.evaluate("document.getElementById('message').textContent") == ""
        assert not any(down for *_, down in a.robots["r2"].trace)  # r2 never drew
