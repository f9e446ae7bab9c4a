"""`python scripts/screenshots.py [--out docs]`: the docs' screenshots, from the running demo.

Runs `arena demo --bots 1` in-process (its data in a throwaway directory) and plays it in
headless Chromium (Debian's, through Playwright) as people would: a player's phone presses Start
and Ready and plays beside the bot, the operator signs in to the console, the operator stops the
game, the player puts a nickname on the board, the kiosk shows it. Before each picture it checks
the figures on screen (`scripts/screenshot_checks.py`): the overhead camera at its configured
rate with latency under 100 ms, every robot tracked by the camera, the player's video under
100 ms, scores on the kiosk. A check that does not pass within the wait refuses: the command
exits 1 naming the check, and no picture is written. Run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import asyncio
import shutil
import sys
import tempfile
from collections.abc import Awaitable, Callable
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import aiohttp  # noqa: E402
import cv2  # noqa: E402
import numpy as np  # noqa: E402
from playwright.async_api import Error as PlaywrightError  # noqa: E402
from playwright.async_api import Page, async_playwright  # noqa: E402

from arena.cli.demo_run import running_demo  # noqa: E402
from arena.sim.demo.live import OVERHEAD_FPS, DemoOptions  # noqa: E402
from arena.sim.ports import free_port_block  # noqa: E402
from scripts.screenshot_checks import (  # noqa: E402
    Refusal,
    check_cameras,
    check_game,
    check_kiosk,
    check_link,
    check_player,
    check_robots,
)
from tests.browser import CHROMIUM_ARGS, chromium_path  # noqa: E402
from tests.pg import make_temp_root  # noqa: E402

SETTLE_S = 90.0  # how long the figures may take to come right on a slow machine
NICKNAME = "Ada"
PHONE = {"width": 412, "height": 860}
PLAYER = {"width": 960, "height": 540}  # a phone held sideways
LAPTOP = {"width": 1440, "height": 900}
TV = {"width": 1920, "height": 1080}
PICTURES = (
    "player-view.png", "demo-home.png", "operator.png", "demo-overhead.jpg", "kiosk.png",
)  # fmt: skip

_TABLE = """(id) => [...document.querySelectorAll(`#${id} tbody tr`)]
  .map((tr) => [...tr.cells].map((td) => td.textContent.trim()))"""


class Refused(Exception):
    """A picture would show a broken product; the refusals say what the page showed."""

    def __init__(self, what: str, refusals: list[Refusal]) -> None:
        """Keep the refusals of the picture `what`."""
        super().__init__(f"{what}: " + "; ".join(str(r) for r in refusals))
        self.refusals = refusals


async def settle(what: str, check: Callable[[], Awaitable[list[Refusal]]]) -> None:
    """Until `check()` finds nothing to refuse; `Refused` with its last findings after SETTLE_S.

    What it still waits for is printed every 10 s, so a slow run says why it is slow.
    """
    refusals: list[Refusal] = []
    loop = asyncio.get_running_loop()
    said = loop.time()
    try:
        async with asyncio.timeout(SETTLE_S):
            while refusals := await check():
                if loop.time() - said >= 10:
                    said = loop.time()
                    print(f"screenshots: {what}: waiting: {refusals[0]}", file=sys.stderr)
                await asyncio.sleep(0.5)
    except TimeoutError:
        raise Refused(what, refusals) from None


async def _text(page: Page, selector: str) -> str:
    """The text of `selector` on `page` now, "" when it is not there (the page moved on)."""
    try:
        return await page.locator(selector).text_content(timeout=2000) or ""
    except PlaywrightError:
        return ""


async def _game_state(http: aiohttp.ClientSession, base: str) -> str:
    """`GET /api/game`'s state."""
    async with http.get(f"{base}/api/game") as response:
        return str((await response.json())["state"])


async def take(out: Path, root: Path) -> list[Path]:
    """Run the demo, check every page and write the pictures into `out`; return their paths."""
    options = DemoOptions(robots=2, bots=1, port=free_port_block(1), data_dir=root)
    async with running_demo(options) as demo, aiohttp.ClientSession() as http:
        sim = demo.sim
        base = sim.base_url
        fps = float(sim.config.cameras[0].fps or OVERHEAD_FPS)
        robots = [r.name for r in sim.config.robots]

        async def running() -> list[Refusal]:
            return check_game(await _game_state(http, base))

        async with async_playwright() as playwright:
            browser = await playwright.chromium.launch(
                executable_path=chromium_path(), headless=True, args=CHROMIUM_ARGS
            )
            step = "the player's phone"
            try:
                phone = await (await browser.new_context(viewport=PLAYER)).new_page()
                await phone.goto(f"{base}/")
                await phone.click("#start:not([disabled])", timeout=SETTLE_S * 1000)
                await phone.click("#ready", timeout=SETTLE_S * 1000)
                await phone.wait_for_url("**/play", timeout=SETTLE_S * 1000)
                await settle("game", running)
                await phone.wait_for_timeout(6000)  # zombies out of the floor and walking

                async def player() -> list[Refusal]:
                    if not phone.url.endswith("/play"):  # the game ended: no waiting helps
                        left = Refusal("player page", f"the phone left /play for {phone.url}")
                        raise Refused("player view", [left])
                    await phone.keyboard.press("Space")
                    latency = await _text(phone, ".hud-latency")
                    return check_player(latency, await _text(phone, ".hud-status"))

                await settle("player view", player)
                await phone.screenshot(path=str(out / "player-view.png"))
                # Its software WebGL would take a core from the demo while the console is read;
                # the player is away for a moment (the game gives 30 s) and registers later.
                await phone.goto("about:blank")

                step = "the operator console"
                console = await (await browser.new_context(viewport=LAPTOP)).new_page()
                await console.goto(f"{base}/operator")
                await console.fill("#password", sim.password)
                await console.press("#password", "Enter")
                await console.wait_for_selector("#console:not([hidden])")

                async def tables() -> list[Refusal]:
                    cameras = await console.evaluate(_TABLE, "cameras")
                    robot_rows = await console.evaluate(_TABLE, "robots")
                    game = check_game(await _game_state(http, base))
                    link = check_link("console link", await _text(console, "#socket-status"))
                    return (
                        game + link + check_cameras(cameras, fps) + check_robots(robot_rows, robots)
                    )

                await settle("operator console", tables)
                await console.screenshot(path=str(out / "operator.png"))
                async with http.get(f"{sim.overhead.url}/shot.jpg") as response:
                    jpeg = np.frombuffer(await response.read(), np.uint8)
                frame = cv2.imdecode(jpeg, cv2.IMREAD_COLOR)
                half = cv2.resize(frame, (960, 540), interpolation=cv2.INTER_AREA)
                cv2.imwrite(str(out / "demo-overhead.jpg"), half)

                step = "the home page"
                home = await (await browser.new_context(viewport=PHONE)).new_page()
                await home.goto(f"{base}/")
                await home.wait_for_selector("#game-title:has-text('Game running')")
                await home.screenshot(path=str(out / "demo-home.png"))

                # The operator ends the game; it is stored, and the player names it.
                step = "registering a nickname"
                await console.click("#act-stop")
                await phone.goto(f"{base}/register")
                await phone.fill("#nickname", NICKNAME)
                await phone.click("#submit")
                await phone.wait_for_selector("#done:not([hidden])")

                step = "the kiosk"
                kiosk = await (await browser.new_context(viewport=TV)).new_page()
                await kiosk.goto(f"{base}/highscores")

                async def board() -> list[Refusal]:
                    empty = await kiosk.is_visible("#empty")
                    rows = await kiosk.locator(".board li:not(.none)").count()
                    link = await kiosk.get_attribute("#link", "data-state") or ""
                    return check_kiosk(empty, await _text(kiosk, "#games"), rows, link)

                await settle("kiosk", board)
                await kiosk.screenshot(path=str(out / "kiosk.png"))
            except PlaywrightError as err:
                raise Refused(step, [Refusal("page", err.message.splitlines()[0])]) from None
            finally:
                await browser.close()
    return [out / name for name in PICTURES]


def main() -> int:
    """Take the screenshots into a scratch folder; only when every check passed, move them."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "docs")
    args = parser.parse_args()
    root = make_temp_root("arena-screenshots-")  # reachable by PostgreSQL's own user
    try:
        with tempfile.TemporaryDirectory(prefix="arena-screenshots-out-") as scratch:
            try:
                taken = asyncio.run(take(Path(scratch), root))
            except Refused as refused:
                print(f"screenshots: refused, nothing written: {refused}", file=sys.stderr)
                return 1
            args.out.mkdir(parents=True, exist_ok=True)
            for path in taken:
                target = args.out / path.name
                shutil.move(path, target)
                print(target)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
