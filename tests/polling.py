"""The one polling helper of the tests: wait until something another task owns comes true."""

from __future__ import annotations

import asyncio
import inspect
from collections.abc import Awaitable, Callable
from typing import Any, TypeVar

T = TypeVar("T")


async def eventually(
    probe: Callable[[], T | Awaitable[T]],
    timeout_s: float = 20.0,
    interval_s: float = 0.02,
    *,
    until: Callable[[T], Any] = bool,
) -> T:
    """Call `probe()` (plain or async) until `until(value)` holds and return that value.

    Fails the test with the last value seen when `timeout_s` passes first, including when one
    awaited probe is still running then. `timeout_s` is a ceiling for a machine busy with other
    work, never a bound the behaviour is held to: a passing test returns as soon as it holds.
    """
    last: Any = "(no answer yet)"
    try:
        async with asyncio.timeout(timeout_s):
            while True:
                value = probe()
                if inspect.isawaitable(value):
                    value = await value
                last = value
                if until(value):  # type: ignore[arg-type]
                    return value  # type: ignore[return-value]
                await asyncio.sleep(interval_s)
    except TimeoutError:
        raise AssertionError(f"not reached within {timeout_s} s; last value: {last!r}") from None
