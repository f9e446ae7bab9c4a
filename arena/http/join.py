"""Where phones join: `GET /api/join` (`{"url": ...}`) and `GET /api/join.svg` (its QR code).

The kiosk shows both. The URL is the one a phone on the LAN can reach (arena.http.addresses):
the Host the kiosk itself was opened with when that came over the network, else the address the
server listens on, or the machine's LAN address when it listens on every one. The scheme is
https when the server has a certificate.
"""

from __future__ import annotations

import functools
import io

import segno
from aiohttp import web

from arena.config import ServerConfig
from arena.http.addresses import join_url, lan_addresses

# Error correction M (15 %): a TV's glare or a smudge over a few modules still reads.
QR_ERROR = "m"


def url_for(server: ServerConfig, request: web.Request) -> str:
    """The join URL of `server` for a page asked for by `request`."""
    return join_url(server.scheme, server.host, server.port, request.host, lan_addresses())


@functools.lru_cache(maxsize=16)  # Host headers are limited to the names the server answers to
def qr_svg(url: str) -> bytes:
    """`url` as a QR code: dark modules on white with the standard quiet zone, sized by CSS."""
    buffer = io.BytesIO()
    segno.make(url, error=QR_ERROR, micro=False).save(
        buffer, kind="svg", border=4, dark="#000", light="#fff", xmldecl=False, omitsize=True
    )
    return buffer.getvalue()


async def join(server: ServerConfig, request: web.Request) -> web.Response:
    """`{"url": "<the join URL>"}`."""
    return web.json_response(
        {"url": url_for(server, request)}, headers={"Cache-Control": "no-store"}
    )


async def join_svg(server: ServerConfig, request: web.Request) -> web.Response:
    """The join URL's QR code as SVG."""
    return web.Response(
        body=qr_svg(url_for(server, request)),
        content_type="image/svg+xml",
        headers={"Cache-Control": "no-store"},
    )


def setup_join(app: web.Application, server: ServerConfig) -> None:
    """Register the join routes of `server` (its scheme, host and port)."""
    app.router.add_get("/api/join", functools.partial(join, server))
    app.router.add_get("/api/join.svg", functools.partial(join_svg, server))
