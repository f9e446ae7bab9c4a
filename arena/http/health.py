"""`GET /health`: liveness plus the state of the database and the outbox."""

from __future__ import annotations

import time

from aiohttp import web

from arena import __version__
from arena.keys import STARTED_AT, STORE


async def health(request: web.Request) -> web.Response:
    """Report `{"status": "ok", "database": "ok"|"down", ...}`."""
    app = request.app
    store = app.get(STORE)
    database = await store.database_status() if store is not None else "down"
    return web.json_response(
        {
            "status": "ok",
            "database": database,
            "outbox_pending": store.outbox_pending if store is not None else 0,
            "version": __version__,
            "uptime_s": round(time.monotonic() - app[STARTED_AT], 3),
        }
    )


def setup_health(app: web.Application) -> None:
    """Register the health route."""
    app.router.add_get("/health", health)
