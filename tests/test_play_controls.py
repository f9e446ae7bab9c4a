"""The player page's controls in real Chromium: keys, touch joystick, fire, and the robot
stopped when the tab is hidden or loses focus (the harness records onDrive/onFire)."""

from __future__ import annotations

import asyncio
import itertools
from collections.abc import AsyncIterator

import pytest
import pytest_asyncio
from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.http.static import setup_static
from arena.sim.fpv.world import DEFAULT_INTRINSICS
from tests.browser import CHROMIUM_ARGS, chromium_path

pytestmark = pytest.mark.browser

MAX_WHEEL = 10  # the player's default wheel limit (rad/s)


@pytest_asyncio.fixture
async def player() -> AsyncIterator:
    """The harness with the whole player (`?hud=1`) in a touch-capable page."""
    from playwright.async_api import async_playwright

    app = web.Application()
    setup_static(app)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    async with async_playwright() as playwright:
        browser = await playwright.chromium.launch(
            executable_path=chromium_path(), headless=True, args=CHROMIUM_ARGS
        )
        try:
            context = await browser.new_context(
                viewport={"width": 960, "height": 540}, has_touch=True
            )
            page = await context.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            await page.goto(str(server.make_url("/static/play/harness.html?hud=1")))
            await page.wait_for_function("document.body.dataset.ready === 'true'")
            camera = {"intrinsics": DEFAULT_INTRINSICS.message(), "offset": {}, "baseHeight": 0.1}
            await page.evaluate("camera => harness.setup(camera)", camera)
            yield page
            assert errors == []
        finally:
            await browser.close()
            await server.close()


async def drives_during(page, seconds: float, action: str = "") -> list[dict]:
    """The drive commands sent while running the script `action` and in the `seconds` after."""
    start = await page.evaluate(
        f"(() => {{ const n = harness.inputs.length; {action}; return n; }})()"
    )
    await asyncio.sleep(seconds)
    inputs = await page.evaluate(f"harness.inputs.slice({start})")
    return [i for i in inputs if "left" in i]


async def test_keys_drive_at_20_hz_and_release_stops(player) -> None:
    page = player
    idle = await drives_during(page, 0.5)
    assert idle and all(d["left"] == 0 and d["right"] == 0 for d in idle)  # heartbeat at rest
    await page.keyboard.down("KeyW")
    forward = await drives_during(page, 1.0)
    # 20 Hz: never faster on average (a timer runs late on a busy machine, never early), steadily.
    gaps = [b["t"] - a["t"] for a, b in itertools.pairwise(forward)]
    assert len(forward) >= 5 and sum(gaps) / len(gaps) >= 45, gaps
    assert sorted(gaps)[len(gaps) // 2] < 120, gaps
    assert all(d["left"] == d["right"] for d in forward[2:])
    assert forward[-1]["left"] == MAX_WHEEL
    await page.keyboard.down("ArrowLeft")
    turning = await drives_during(page, 0.3)
    assert turning[-1]["left"] < turning[-1]["right"] == MAX_WHEEL  # a left curve
    await page.keyboard.up("KeyW")
    await page.keyboard.up("ArrowLeft")
    released = await drives_during(page, 0.3)
    assert released[-1] == {**released[-1], "left": 0, "right": 0}


async def test_lost_focus_and_hidden_tab_stop_the_robot(player) -> None:
    page = player
    await page.keyboard.down("KeyS")
    backing = await drives_during(page, 0.3)
    assert backing[-1]["left"] == -MAX_WHEEL
    after_blur = await drives_during(page, 0.4, "window.dispatchEvent(new Event('blur'))")
    # One stop, then silence: a browser without focus drives nothing (the watchdog stops it too).
    assert [(d["left"], d["right"]) for d in after_blur] == [(0, 0)]
    await page.evaluate("window.dispatchEvent(new Event('focus'))")
    await page.keyboard.up("KeyS")
    assert (await drives_during(page, 0.3))[-1]["left"] == 0  # the held key was released
    await page.keyboard.down("KeyW")
    await asyncio.sleep(0.2)
    hide = (
        "Object.defineProperty(document, 'visibilityState', {value: 'hidden', configurable: true});"
        "document.dispatchEvent(new Event('visibilitychange'))"
    )
    hidden = await drives_during(page, 0.4, hide)
    assert [(d["left"], d["right"]) for d in hidden] == [(0, 0)]


async def test_touch_joystick_drives_and_a_cancelled_touch_releases(player) -> None:
    page = player
    box = await page.locator(".joystick").bounding_box()
    assert box is not None and box["width"] > 50, "the touch joystick is shown on a touch screen"
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    await page.evaluate(
        """([x, y]) => {
          const stick = document.querySelector('.joystick');
          const at = (type, dy) => stick.dispatchEvent(new PointerEvent(type,
            {pointerId: 7, pointerType: 'touch', clientX: x, clientY: y + dy, bubbles: true}));
          at('pointerdown', 0);
          at('pointermove', -1000);
        }""",
        [cx, cy],
    )
    pushed = await drives_during(page, 0.3)
    assert pushed[-1]["left"] == pushed[-1]["right"] == MAX_WHEEL  # pushed up to the rim
    cancel = (
        "document.querySelector('.joystick').dispatchEvent(new PointerEvent('pointercancel',"
        " {pointerId: 7, pointerType: 'touch', bubbles: true}))"
    )
    cancelled = await drives_during(page, 0.3, cancel)
    assert cancelled[-1]["left"] == 0 and cancelled[-1]["right"] == 0


async def test_fire_on_space_click_and_the_button_once_per_press(player) -> None:
    page = player
    start = await page.evaluate("harness.inputs.length")
    await page.keyboard.down("Space")
    await page.keyboard.down("Space")  # an auto-repeat: no second shot
    await page.keyboard.up("Space")
    await page.mouse.click(480, 300)
    await page.locator(".fire").dispatch_event("pointerdown")
    await asyncio.sleep(0.1)
    fired = [i for i in await page.evaluate(f"harness.inputs.slice({start})") if i.get("fire")]
    assert len(fired) == 3
