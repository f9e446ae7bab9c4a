"""`GET /health`: liveness plus the state of the database and the outbox."""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

from aiohttp import web

from arena import __version__

if TYPE_CHECKING:  # the store package pulls in asyncpg
    from arena.store import Store


async def health(
    started_at: float, store: Callable[[], Store | None], request: web.Request
) -> web.Response:
    """Report `{"status": "ok", "database": "ok"|"down", ...}` (the store None: not open yet)."""
    opened = store()
    database = await opened.database_status() if opened is not None else "down"
    return web.json_response(
        {
            "status": "ok",
            "database": database,
            "outbox_pending": opened.outbox_pending if opened is not None else 0,
            "version": __version__,
            "uptime_s": round(time.monotonic() - started_at, 3),
        }
    )


def setup_health(
    app: web.Application, started_at: float, store: Callable[[], Store | None]
) -> None:
    """Register the health route: up since `started_at` (time.monotonic), over `store()`."""
    app.router.add_get("/health", functools.partial(health, started_at, store))
