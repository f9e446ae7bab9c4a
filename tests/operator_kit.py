"""Signing in as the operator from tests: a real login over HTTP, its cookie for other clients."""

from __future__ import annotations

from typing import Any

from aiohttp import ClientSession, CookieJar

from arena.access.auth import COOKIE_NAME

PASSWORD = "correct horse battery"


async def operator_cookie(base_url: str, password: str = PASSWORD) -> str:
    """`POST /api/operator/login` and return the `Cookie` header value of the new session."""
    async with (
        ClientSession(cookie_jar=CookieJar(unsafe=True)) as http,
        http.post(f"{base_url}/api/operator/login", json={"password": password}) as r,
    ):
        assert r.status == 200, await r.text()
        morsel = r.cookies[COOKIE_NAME]
    return f"{COOKIE_NAME}={morsel.value}"


async def sign_in_console(page: Any, url: str, width: int = 1600, height: int = 1000) -> None:
    """Open the operator console at `url` in a Playwright page of width x height, signed in."""
    await page.set_viewport_size({"width": width, "height": height})
    await page.goto(url)
    await page.fill("#password", PASSWORD)
    await page.click("#login button[type=submit]")
