"""The tests' polling helper: returns the value that held, fails naming the last one it saw."""

from __future__ import annotations

import asyncio

import pytest

from tests.polling import eventually


async def test_returns_the_first_value_that_holds_from_plain_and_async_probes() -> None:
    seen = iter(range(100))
    assert await eventually(lambda: next(seen), until=lambda n: n >= 3) == 3

    async def answer() -> dict:
        await asyncio.sleep(0)
        return {"ready": True}

    assert await eventually(answer, until=lambda body: body["ready"]) == {"ready": True}


async def test_fails_after_the_timeout_with_the_last_value() -> None:
    with pytest.raises(AssertionError, match=r"within 0.1 s; last value: 'waiting'"):
        await eventually(lambda: "waiting", 0.1, until=lambda value: value == "done")


async def test_a_probe_that_hangs_is_cut_at_the_timeout() -> None:
    async def hang() -> None:
        await asyncio.sleep(60)

    loop = asyncio.get_running_loop()
    started = loop.time()
    with pytest.raises(AssertionError, match=r"no answer yet"):
        await eventually(hang, 0.1)
    assert loop.time() - started < 1.0
