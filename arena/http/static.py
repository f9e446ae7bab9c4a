"""Static files: the browser pages in web/ and the npm packages they import under /vendor/.

`/static/` serves the pages' own files only: known suffixes, nothing under node_modules/ or test/,
no dotfiles, and not package.json or package-lock.json. Every HTML page is served with the one
import map (IMPORT_MAP) in place of its `<!-- importmap -->` line, so the pages' ES modules import
"three" and "socket.io-client" by name.
"""

from __future__ import annotations

import asyncio
import json
import logging
from pathlib import Path, PurePosixPath

from aiohttp import web

_LOGGER = logging.getLogger(__name__)

# Installed from a wheel the pages are package data (arena/web/, copied there by setup.py); in a
# checkout (editable install) they are the checkout's web/.
_PACKAGED = Path(__file__).resolve().parent.parent / "web"
WEB_DIR = (
    _PACKAGED if (_PACKAGED / "home" / "index.html").is_file() else _PACKAGED.parent.parent / "web"
)
# URL prefix -> folder inside web/node_modules; the import map points here.
VENDOR = {
    "/vendor/three": "three",
    "/vendor/socket.io-client": "socket.io-client/dist",
}
# Module name -> URL, for every page (browsers take an import map only inline, in the page).
IMPORT_MAP = {
    "three": "/vendor/three/build/three.module.js",
    "three/addons/": "/vendor/three/examples/jsm/",
    "socket.io-client": "/vendor/socket.io-client/socket.io.esm.min.js",
}
IMPORT_MAP_MARK = "<!-- importmap -->"
_IMPORT_MAP_TAG = (
    f'<script type="importmap">{json.dumps({"imports": IMPORT_MAP}, separators=(",", ":"))}'
    "</script>"
)


PAGE_SUFFIXES = frozenset(
    {".html", ".js", ".mjs", ".css", ".png", ".jpg", ".jpeg", ".svg", ".webp", ".ico", ".woff2"}
)
# npm's folder, the node tests, and the lint and type-check configs at web/'s top.
NOT_SERVED = frozenset({"node_modules", "test", "eslint.config.js"})


# Page URL -> its HTML file in web/: each page is a folder holding its index.html and its own
# scripts and styles (`/` is home/), and what several pages use is in shared/.
PAGES = {
    "/": "home/index.html",  # home: the game's state, Start, the ready step
    "/play": "play/index.html",  # the player page
    "/register": "register/index.html",  # a nickname for the last finished game
    "/highscores": "highscores/index.html",  # the kiosk
    "/draw": "draw/index.html",  # the drawing page
}
OPERATOR_PAGE = "operator/index.html"  # /operator, served by arena.http.operator


# Every page is cross-origin isolated: no other site's window keeps a handle on it (COOP) and it
# loads nothing from another origin (COEP; the pages load only from this server). Isolation also
# gives the page's clock 5 us steps instead of 100 us ones, which the player page's frame pacing
# and its latency figures measure with. No other site may frame a page either: the console's
# emergency stop cannot be clicked through a decoy.
PAGE_HEADERS = {
    "Cache-Control": "no-cache",
    "Cross-Origin-Opener-Policy": "same-origin",
    "Cross-Origin-Embedder-Policy": "require-corp",
    "Content-Security-Policy": "frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "same-origin",
}


async def html_page(path: Path) -> web.Response:
    """An HTML file of web/ with the import map in place of its mark."""
    text = await asyncio.to_thread(path.read_text, encoding="utf-8")
    return web.Response(
        text=text.replace(IMPORT_MAP_MARK, _IMPORT_MAP_TAG, 1),
        content_type="text/html",
        headers=PAGE_HEADERS,
    )


def _page(path: Path):
    """A handler answering with one HTML page."""

    async def page(request: web.Request) -> web.Response:
        """The page."""
        return await html_page(path)

    return page


def page_file(web_dir: Path, relative: str) -> Path | None:
    """The file of web/ that `/static/<relative>` names, or None when it is not a page's file."""
    parts = PurePosixPath(relative).parts
    if not parts or len(relative) > 512 or "\\" in relative or "\x00" in relative:
        return None
    if parts[0] in NOT_SERVED or any(p.startswith(".") for p in parts):
        return None
    if PurePosixPath(relative).suffix.lower() not in PAGE_SUFFIXES:
        return None
    root = web_dir.resolve()
    path = (root / relative).resolve()
    if not path.is_relative_to(root) or not path.is_file():
        return None
    return path


def _static_handler(web_dir: Path):
    """The `/static/{path}` handler serving `web_dir`'s page files."""

    async def static_file(request: web.Request) -> web.StreamResponse:
        """One page file, or 404."""
        path = page_file(web_dir, request.match_info["path"])
        if path is None:
            raise web.HTTPNotFound()
        if path.suffix.lower() == ".html":
            return await html_page(path)
        return web.FileResponse(path)

    return static_file


def setup_static(
    app: web.Application, web_dir: Path = WEB_DIR, replaced: tuple[str, ...] = ()
) -> None:
    """Serve web/ at / and the vendored npm packages under /vendor/; the pages at `replaced` are
    the caller's own (the replay's player view)."""
    for url, html in PAGES.items():
        if url not in replaced:
            app.router.add_get(url, _page(web_dir / html))
    modules = web_dir / "node_modules"
    for prefix, folder in VENDOR.items():
        path = modules / folder
        if path.is_dir():
            app.router.add_static(prefix, path)
        else:
            _LOGGER.warning("%s missing: run `make demo` or `npm ci --prefix web`", path)
    app.router.add_get("/static/{path:.+}", _static_handler(web_dir), name="static")
