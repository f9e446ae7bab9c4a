"""The server's last cleanup context freezes start-up's objects: full collections skip them."""

from __future__ import annotations

import gc

from aiohttp import web

from arena.app.memory import memory_context


def _walked(obj: object) -> bool:
    """Whether the collector's passes look at `obj` (frozen objects are not among its objects)."""
    return any(o is obj for o in gc.get_objects())


async def test_start_up_objects_are_frozen_while_serving_and_released_at_shutdown() -> None:
    app = web.Application()
    made_at_start_up = [[i] for i in range(100_000)]  # what the services built
    context = memory_context(app)
    await anext(context)
    try:
        assert gc.get_freeze_count() >= len(made_at_start_up)
        assert not _walked(made_at_start_up)
        made_while_serving = [[1]]
        assert _walked(made_while_serving)  # what comes later is collected as usual
    finally:
        async for _ in context:
            pass
    assert gc.get_freeze_count() == 0
    assert _walked(made_at_start_up)
