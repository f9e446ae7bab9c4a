"""JSON errors for the API: every route raises `json_error`; unknown paths, wrong methods and
handler bugs are answered in the same `{"error": reason}` shape by the middleware."""

from __future__ import annotations

import logging
from collections.abc import Awaitable, Callable

from aiohttp import web

from arena.jsonapi import error_body, json_error

_LOGGER = logging.getLogger(__name__)

# Where robots, microcontrollers and scripts talk to the server; they get {"error": reason}.
API_PREFIXES = ("/api/", "/agents", "/goal", "/agentReady/", "/agentGo/")
STATIC_PREFIXES = ("/static/", "/vendor/")

Handler = Callable[[web.Request], Awaitable[web.StreamResponse]]


def _is_api(path: str) -> bool:
    """Whether `path` belongs to the JSON API (and not to the pages or static files)."""
    return path.startswith(API_PREFIXES)


@web.middleware
async def json_errors(request: web.Request, handler: Handler) -> web.StreamResponse:
    """Answer API requests that fail with `{"error": reason}` and the right status.

    Handlers that already answer in JSON are passed through; a handler that raises anything
    else is logged and answered with 500 in JSON instead of aiohttp's plain text page.
    """
    if not _is_api(request.path):
        try:
            return await handler(request)
        except OSError as err:
            # aiohttp's static files let the OS judge the name: one too long for the file system
            # (ENAMETOOLONG) would be a 500; it is simply not a file we have.
            if not request.path.startswith(STATIC_PREFIXES):
                raise
            _LOGGER.debug("static %s: %s", request.path[:200], err)
            raise web.HTTPNotFound() from None
    try:
        return await handler(request)
    except web.HTTPException as exc:
        if exc.status < 400 or exc.content_type == "application/json":
            raise
        # aiohttp's own (404 for an unknown path, 405): the same shape as the routes' errors.
        headers = {"Allow": exc.headers["Allow"]} if "Allow" in exc.headers else None
        return web.Response(
            status=exc.status,
            text=error_body(exc.reason),
            content_type="application/json",
            headers=headers,
        )
    except Exception:
        _LOGGER.exception("%s %s failed", request.method, request.path[:200])
        raise json_error(web.HTTPInternalServerError, "internal server error") from None
