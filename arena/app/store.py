"""The score store's cleanup context: embedded PostgreSQL unless a database URL is given."""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator, Callable

from aiohttp import web

from arena.app.keys import CONFIG, STORE
from arena.app.services import Service

_LOGGER = logging.getLogger(__name__)


def store_context(
    database_url: str | None,
) -> Callable[[web.Application], AsyncIterator[None]]:
    """Cleanup context that opens the store for the app's lifetime and closes it on shutdown."""

    async def store_context(app: web.Application) -> AsyncIterator[None]:
        """Open the store (its heavy imports only now), yield, close it."""
        from arena.store import Store

        config = app[CONFIG]
        store = await Store.open(
            database_url, config.server.data_dir, arena=config.league.arena or ""
        )
        app[STORE] = store
        _LOGGER.info("score store open (database %s)", await store.database_status())
        yield
        _LOGGER.info("closing the score store")
        await store.close()

    return store_context


def store_service(database_url: str | None) -> Service:
    """The store's context for `database_url` (None: the embedded cluster)."""
    return Service("store", store_context(database_url), needs=(CONFIG,), provides=(STORE,))
