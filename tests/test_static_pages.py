"""The pages are served with the one import map: every HTML file of web/ has its mark, and every
page the server answers carries the map (IMPORT_MAP) in its place, pointing at served modules."""

from __future__ import annotations

import json
import re
from collections.abc import AsyncIterator

import pytest_asyncio
from aiohttp import web
from aiohttp.test_utils import TestClient, TestServer

from arena.http.operator import operator_page
from arena.http.static import IMPORT_MAP, IMPORT_MAP_MARK, PAGES, WEB_DIR, setup_static

MAP = re.compile(r'<script type="importmap">(.*?)</script>', re.S)


def test_every_page_of_web_has_the_mark_and_no_map_of_its_own() -> None:
    pages = [p for p in WEB_DIR.rglob("*.html") if "node_modules" not in p.parts]
    assert len(pages) >= 7
    for page in pages:
        text = page.read_text(encoding="utf-8")
        assert text.count(IMPORT_MAP_MARK) == 1 and not MAP.search(text), page
        assert text.index(IMPORT_MAP_MARK) < text.index("</head>"), page


SERVED_PAGES = [*PAGES, "/operator", "/static/play/harness.html"]


@pytest_asyncio.fixture
async def client() -> AsyncIterator[TestClient]:
    """The pages as the server serves them (static files and the console's page)."""
    app = web.Application()
    setup_static(app)
    app.router.add_get("/operator", operator_page)
    async with TestClient(TestServer(app, host="127.0.0.1")) as client:
        yield client


async def test_served_pages_carry_the_import_map_and_its_modules_are_there(client) -> None:
    for path in SERVED_PAGES:
        answer = await client.get(path)
        assert answer.status == 200 and answer.content_type == "text/html", path
        text = await answer.text()
        assert IMPORT_MAP_MARK not in text, path
        (found,) = MAP.findall(text)
        assert json.loads(found) == {"imports": IMPORT_MAP}, path
    for name, url in IMPORT_MAP.items():
        module = url + "controls/OrbitControls.js" if url.endswith("/") else url
        answer = await client.get(module)
        assert answer.status == 200 and "javascript" in answer.content_type, name


async def test_served_pages_are_isolated_and_cannot_be_framed(client) -> None:
    for path in SERVED_PAGES:
        headers = (await client.get(path)).headers
        assert headers["Cross-Origin-Opener-Policy"] == "same-origin", path
        assert headers["Cross-Origin-Embedder-Policy"] == "require-corp", path
        assert headers["Content-Security-Policy"] == "frame-ancestors 'none'", path
        assert headers["X-Content-Type-Options"] == "nosniff", path
