"""`python scripts/screenshots.py [--out docs]`: the README's screenshots, from a headless demo.

Runs `arena demo --headless --bots 2` in-process (its data in a throwaway directory), waits for
the bots' game to be running, then takes, in headless Chromium (Debian's, through Playwright):
the home page, the operator console signed in with the demo's password, the kiosk when the
server has one, and one frame of the live overhead camera as the localization reads it.
"""

from __future__ import annotations

import argparse
import asyncio
import shutil
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import aiohttp  # noqa: E402
import cv2  # noqa: E402
import numpy as np  # noqa: E402

from arena.cli.demo_run import running_demo  # noqa: E402
from arena.sim.demo.live import DemoOptions  # noqa: E402
from arena.sim.ports import free_port_block  # noqa: E402
from tests.browser import CHROMIUM_ARGS, chromium_path  # noqa: E402
from tests.pg import make_temp_root  # noqa: E402


async def _until_running(http: aiohttp.ClientSession, base: str) -> None:
    """Until `GET /api/game` says running (the bots' game started by itself)."""
    async with asyncio.timeout(60):
        while True:
            async with http.get(f"{base}/api/game") as response:
                if response.status == 200 and (await response.json())["state"] == "running":
                    return
            await asyncio.sleep(0.5)


async def take(out: Path, root: Path) -> list[Path]:
    """Run the demo and write the screenshots into `out`; return their paths."""
    from playwright.async_api import async_playwright

    written = []
    options = DemoOptions(robots=2, bots=2, headless=True, port=free_port_block(1), data_dir=root)
    async with running_demo(options) as demo, aiohttp.ClientSession() as http:
        base = demo.sim.base_url
        await _until_running(http, base)
        await asyncio.sleep(8)  # a few zombies down, the score moving
        async with http.get(f"{demo.sim.overhead.url}/shot.jpg") as response:
            frame = cv2.imdecode(np.frombuffer(await response.read(), np.uint8), cv2.IMREAD_COLOR)
        path = out / "demo-overhead.jpg"
        cv2.imwrite(str(path), cv2.resize(frame, (960, 540), interpolation=cv2.INTER_AREA))
        written.append(path)
        async with async_playwright() as playwright:
            browser = await playwright.chromium.launch(
                executable_path=chromium_path(), headless=True, args=CHROMIUM_ARGS
            )
            try:
                page = await browser.new_page(viewport={"width": 1280, "height": 800})
                await page.goto(f"{base}/")
                await page.wait_for_timeout(3000)
                written.append(out / "demo-home.png")
                await page.screenshot(path=str(written[-1]))
                async with http.get(f"{base}/highscores") as response:
                    kiosk = response.status == 200
                if kiosk:
                    await page.goto(f"{base}/highscores")
                    await page.wait_for_timeout(2000)
                    written.append(out / "demo-kiosk.png")
                    await page.screenshot(path=str(written[-1]))
                await page.goto(f"{base}/operator")
                await page.fill("#password", demo.sim.password)
                await page.press("#password", "Enter")
                await page.wait_for_timeout(3000)
                written.append(out / "demo-operator.png")
                await page.screenshot(path=str(written[-1]))
            finally:
                await browser.close()
    return written


def main() -> int:
    """Take the screenshots; print where they went."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "docs")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    root = make_temp_root("arena-screenshots-")  # reachable by PostgreSQL's own user
    try:
        for path in asyncio.run(take(args.out, root)):
            print(path)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
