"""The one task lifecycle: start (held, failures logged), stop (cancel and await)."""

from __future__ import annotations

import asyncio
import gc
import logging

import pytest

from arena.tasks import start_task, stop_tasks


async def test_a_started_task_is_held_until_done_even_without_a_reference() -> None:
    done = asyncio.Event()

    async def work() -> None:
        await asyncio.sleep(0)
        gc.collect()  # a task only the loop knows of could be collected here
        done.set()

    start_task(work(), "held")
    gc.collect()
    await asyncio.wait_for(done.wait(), timeout=30)


async def test_a_failing_task_is_logged_when_it_fails(caplog: pytest.LogCaptureFixture) -> None:
    async def fail() -> None:
        raise RuntimeError("camera gone")

    task = start_task(fail(), "reader")
    with caplog.at_level(logging.ERROR, logger="arena.tasks"):
        await asyncio.wait([task])
        await asyncio.sleep(0)  # the done callbacks run on the next pass of the loop
    (record,) = [r for r in caplog.records if r.name == "arena.tasks"]
    assert "'reader' failed" in record.getMessage()
    assert record.exc_info is not None and "camera gone" in str(record.exc_info[1])
    await stop_tasks(task)  # stopping it later does not raise its error again


async def test_stop_cancels_and_waits_for_every_task_and_skips_none() -> None:
    cleaned: list[str] = []

    async def forever(name: str) -> None:
        try:
            await asyncio.Event().wait()
        finally:
            await asyncio.sleep(0)  # clean-up that itself awaits still runs to its end
            cleaned.append(name)

    tasks = [start_task(forever(n), n) for n in ("a", "b")]
    await asyncio.sleep(0)
    await stop_tasks(tasks[0], None, tasks[1])
    assert sorted(cleaned) == ["a", "b"]
    assert all(t.cancelled() for t in tasks)


async def test_stop_does_not_swallow_the_cancellation_of_its_caller() -> None:
    stopping = asyncio.Event()

    async def slow_to_stop() -> None:
        try:
            await asyncio.Event().wait()
        except asyncio.CancelledError:
            stopping.set()
            await asyncio.Event().wait()  # its clean-up waits until cancelled once more

    slow = start_task(slow_to_stop(), "slow")
    await asyncio.sleep(0)
    stopper = asyncio.create_task(stop_tasks(slow))
    await asyncio.wait_for(stopping.wait(), timeout=30)
    stopper.cancel()  # e.g. the server's shutdown ran out of time
    with pytest.raises(asyncio.CancelledError):
        await stopper
    assert slow.cancelled()
