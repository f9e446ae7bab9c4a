"""One lifecycle for the server's background tasks: start, cancel, await, log.

`start_task` holds a reference to the task until it is done (the event loop keeps only a weak one)
and logs the error a task fails with when it fails, not when somebody finally awaits it.
`stop_tasks` cancels and waits for every task given; it never swallows a cancellation of the task
that calls it, and never raises a stopped task's own error (that was logged when it happened).
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Coroutine
from typing import Any, TypeVar

_LOGGER = logging.getLogger(__name__)

T = TypeVar("T")

_RUNNING: set[asyncio.Task[Any]] = set()


def start_task(coro: Coroutine[Any, Any, T], name: str) -> asyncio.Task[T]:
    """Run `coro` as a task named `name`, held until done, its failure logged."""
    task = asyncio.create_task(coro, name=name)
    _RUNNING.add(task)
    task.add_done_callback(_finished)
    return task


def _finished(task: asyncio.Task[Any]) -> None:
    _RUNNING.discard(task)
    if task.cancelled():
        return
    error = task.exception()
    if error is not None:
        _LOGGER.error("task %r failed", task.get_name(), exc_info=error)


async def stop_tasks(*tasks: asyncio.Future[Any] | None) -> None:
    """Cancel the tasks (or futures; None: nothing to stop) and wait until every one has finished."""
    live = [task for task in tasks if task is not None]
    for task in live:
        task.cancel()
    if live:
        await asyncio.gather(*live, return_exceptions=True)
