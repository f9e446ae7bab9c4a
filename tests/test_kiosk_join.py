"""The kiosk's QR code: the URL phones join at, readable from a 1920x1080 screenshot."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from aiohttp import ClientSession

from arena.cli.serve import running_server
from arena.http.addresses import lan_addresses
from tests.browser import CHROMIUM_ARGS, chromium_path
from tests.http_kit import served_config, serving
from tests.serve_kit import free_port


async def test_the_join_url_is_what_a_phone_can_reach(tmp_path: Path, pg_database: str) -> None:
    # Listening on every address (the socket itself is bound to loopback by the test kit).
    config = served_config(tmp_path, server={"host": "0.0.0.0", "allowed_hosts": ["arena.test"]})
    async with serving(config, pg_database) as served, ClientSession() as http:
        port = config.server.port

        async def join(host: str) -> str:
            headers = {"Host": host}
            async with http.get(f"{served.url}/api/join", headers=headers) as response:
                assert response.status == 200
                return (await response.json())["url"]

        assert await join(f"arena.test:{served.port}") == f"http://arena.test:{served.port}/"
        lan = lan_addresses()
        expected = f"http://{lan[0]}:{port}/" if lan else f"http://127.0.0.1:{served.port}/"
        if lan and ":" in lan[0]:
            expected = f"http://[{lan[0]}]:{port}/"
        # The kiosk TV plugged into the server itself: not 127.0.0.1, the LAN address.
        assert await join(f"127.0.0.1:{served.port}") == expected
        async with http.get(f"{served.url}/api/join.svg") as response:
            assert response.content_type == "image/svg+xml"
            svg = await response.read()
        assert svg.startswith(b"<svg") and b"viewBox" in svg


def decode_qr(png: bytes) -> str:
    image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_GRAYSCALE)
    text, points, _ = cv2.QRCodeDetector().detectAndDecode(image)
    assert points is not None, "no QR code found in the screenshot"
    return text


@pytest.mark.browser
async def test_the_kiosk_on_a_tv_shows_the_join_url_as_a_qr_code(
    tmp_path: Path, pg_database: str
) -> None:
    # The TV opened the kiosk by the server's LAN name (arena.test, mapped to a loopback address
    # by Chromium alone): the code says that name.
    port = free_port()
    config = served_config(
        tmp_path, server={"host": "127.0.0.2", "port": port, "allowed_hosts": ["arena.test"]}
    )
    from playwright.async_api import async_playwright

    rules = ["--host-resolver-rules=MAP arena.test 127.0.0.2", "--disable-features=HttpsUpgrades"]
    async with running_server(config, pg_database), async_playwright() as playwright:
        browser = await playwright.chromium.launch(
            executable_path=chromium_path(), headless=True, args=[*CHROMIUM_ARGS, *rules]
        )
        try:
            page = await browser.new_page(viewport={"width": 1920, "height": 1080})
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            await page.goto(f"http://arena.test:{port}/highscores")
            await page.wait_for_selector("#join:not([hidden])")
            await page.wait_for_function("document.getElementById('join-qr').complete")
            png = await page.screenshot(path=str(tmp_path / "kiosk-join.png"))
            size = await page.eval_on_selector("#join-qr", "e => e.getBoundingClientRect().width")
            url_text = await page.text_content("#join-url")
            scroll = await page.evaluate("document.documentElement.scrollHeight")
            assert errors == []
        finally:
            await browser.close()
    join = f"http://arena.test:{port}/"
    assert decode_qr(png) == join
    assert url_text == join.rstrip("/")
    assert size >= 0.33 * 1080  # a third of the screen's height: readable across a room
    assert scroll == 1080  # nothing scrolls
