"""Start-up's objects out of the garbage collector's way (the last cleanup context).

What the contexts before this one built (modules, numba's compiled kernels, OpenCV, the config,
the game world) lives until shutdown; `gc.freeze` moves it to the permanent generation, so the
collector's full passes no longer walk it. With numba and OpenCV imported a full pass walked about
160 000 objects: 30-120 ms on a quiet 2-core machine, more than three game ticks, during which
nothing else on the loop (ticks, poses, video) moves.
"""

from __future__ import annotations

import gc
from collections.abc import AsyncIterator

from aiohttp import web

from arena.app.services import Service


async def memory_context(app: web.Application) -> AsyncIterator[None]:
    """Collect once and freeze what survived; unfreeze at shutdown."""
    gc.collect()
    gc.freeze()
    yield
    gc.unfreeze()


MEMORY = Service("memory", memory_context)
