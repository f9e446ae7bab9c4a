"""Chromium contexts for the live page tests: a fresh browser per test, several contexts (each its
own cookies: a player's phone, the kiosk's TV, the operator's laptop), and page screenshots kept
as test artifacts."""

from __future__ import annotations

from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest_asyncio

from tests.browser import CHROMIUM_ARGS, chromium_path

PHONE = {"width": 412, "height": 860}
PLAYER = {"width": 960, "height": 540}
TV = {"width": 1920, "height": 1080}
LAPTOP = {"width": 1440, "height": 900}


@dataclass
class Pages:
    """Opens pages in new contexts; collects page errors and dialogs (none may happen)."""

    browser: Any
    artifacts: Path
    errors: list[str] = field(default_factory=list)
    dialogs: list[str] = field(default_factory=list)

    async def open(self, url: str, viewport: dict[str, int]) -> Any:
        """A page in a context of its own (its own cookies) at `url`."""
        context = await self.browser.new_context(viewport=viewport)
        page = await context.new_page()
        page.on("pageerror", lambda exc: self.errors.append(f"{page.url}: {exc}"))
        page.on("dialog", self._dialog)
        await page.goto(url)
        return page

    async def _dialog(self, dialog: Any) -> None:
        self.dialogs.append(dialog.message)
        await dialog.dismiss()

    async def shot(self, page: Any, name: str) -> Path:
        """A screenshot of `page`, kept under the test's artifact folder."""
        path = self.artifacts / f"{name}.png"
        await page.screenshot(path=str(path))
        return path


async def play_from_home(page: Any, base: str) -> None:
    """On the home page: Start, then Ready, which leads to /play."""
    await page.wait_for_selector("#start:not([disabled])")
    await page.click("#start")
    await page.wait_for_selector("#ready-step:not([hidden])")
    await page.click("#ready")
    await page.wait_for_url(f"{base}/play")


@pytest_asyncio.fixture
async def pages(tmp_path: Path) -> AsyncIterator[Pages]:
    """Headless Chromium; screenshots in `<tmp_path>/screenshots`."""
    from playwright.async_api import async_playwright

    artifacts = tmp_path / "screenshots"
    artifacts.mkdir()
    async with async_playwright() as playwright:
        browser = await playwright.chromium.launch(
            executable_path=chromium_path(), headless=True, args=CHROMIUM_ARGS
        )
        try:
            yield Pages(browser, artifacts)
        finally:
            for context in browser.contexts:
                await context.close()  # the pages' websockets first: the server waits for them
            await browser.close()
