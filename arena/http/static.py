"""Static files: the browser client in web/ and its npm packages under /vendor/."""

from __future__ import annotations

import logging
from pathlib import Path

from aiohttp import web

_LOGGER = logging.getLogger(__name__)

# Installed from a wheel the pages are package data (arena/web/, copied there by setup.py); in a
# checkout (editable install) they are the checkout's web/.
_PACKAGED = Path(__file__).resolve().parent.parent / "web"
WEB_DIR = _PACKAGED if (_PACKAGED / "index.html").is_file() else _PACKAGED.parent.parent / "web"
# URL prefix -> folder inside web/node_modules; the import map in the pages points here.
VENDOR = {
    "/vendor/three": "three",
    "/vendor/socket.io-client": "socket.io-client/dist",
}


async def index(request: web.Request) -> web.FileResponse:
    """The landing page."""
    return web.FileResponse(WEB_DIR / "index.html")


async def play(request: web.Request) -> web.FileResponse:
    """The player page (web/play/)."""
    return web.FileResponse(WEB_DIR / "play" / "index.html")


def setup_static(app: web.Application, web_dir: Path = WEB_DIR) -> None:
    """Serve web/ at / and the vendored npm packages under /vendor/."""
    app.router.add_get("/", index)
    app.router.add_get("/play", play)
    modules = web_dir / "node_modules"
    for prefix, folder in VENDOR.items():
        path = modules / folder
        if path.is_dir():
            app.router.add_static(prefix, path)
        else:
            _LOGGER.warning("%s missing: run `make demo` or `npm ci --prefix web`", path)
    app.router.add_static("/static", web_dir, name="static")
