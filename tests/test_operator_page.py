"""The operator page in Chromium: a password form until signed in, then the console; the session
cookie is HttpOnly and SameSite=Strict and the password is never on the page."""

from __future__ import annotations

from pathlib import Path

import pytest

from arena.access.auth import COOKIE_NAME
from tests.http_kit import served_config, serving
from tests.operator_kit import PASSWORD

pytestmark = pytest.mark.browser


async def test_sign_in_and_out_in_a_real_browser(
    pg_database: str, tmp_path: Path, browser_page
) -> None:
    page = browser_page
    async with serving(served_config(tmp_path), pg_database) as server:
        await page.goto(f"{server.url}/operator")
        await page.wait_for_selector("#login:not([hidden])")
        assert await page.locator("#password").get_attribute("type") == "password"
        await page.fill("#password", "not the password")
        await page.click("#login button[type=submit]")
        await page.wait_for_selector("#login-error:has-text('wrong password')")
        await page.fill("#password", PASSWORD)
        await page.click("#login button[type=submit]")
        await page.wait_for_selector("#console:not([hidden])")
        assert await page.locator("#login").is_hidden()
        cookies = {c["name"]: c for c in await page.context.cookies()}
        cookie = cookies[COOKIE_NAME]
        assert cookie["httpOnly"] is True and cookie["sameSite"] == "Strict"
        assert PASSWORD not in await page.content()
        assert await page.evaluate("document.cookie") == ""  # scripts cannot read it
        await page.reload()
        await page.wait_for_selector("#console:not([hidden])")  # the session survives a reload
        await page.click("#logout")
        await page.wait_for_selector("#login:not([hidden])")


async def test_without_a_password_the_page_says_how_to_set_one(
    pg_database: str, tmp_path: Path, browser_page
) -> None:
    page = browser_page
    async with serving(served_config(tmp_path, password=None), pg_database) as server:
        await page.goto(f"{server.url}/operator")
        await page.wait_for_selector("#no-password:not([hidden])")
        text = await page.locator("#no-password").inner_text()
        assert "ARENA_OPERATOR_PASSWORD" in text and "[operator]" in text
        assert await page.locator("#login").is_hidden()
