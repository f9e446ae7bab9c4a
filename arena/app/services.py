"""Cleanup contexts that say what they need: the application keys each one reads and sets.

`checked_contexts` runs when the app is built, before anything starts: a context that needs a key
neither `build_app` nor a context before it sets is an error naming both, instead of a KeyError
in the middle of start-up (or a service reading a neighbour that is not up yet).
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable, Iterable
from dataclasses import dataclass
from typing import Any

from aiohttp import web

CleanupContext = Callable[[web.Application], AsyncIterator[None]]


class MissingService(RuntimeError):
    """A cleanup context needs a key nothing before it sets."""


@dataclass(frozen=True)
class Service:
    """A cleanup context with the keys it `needs` (set before it starts) and `provides`."""

    name: str
    context: CleanupContext
    needs: tuple[web.AppKey[Any], ...] = ()
    provides: tuple[web.AppKey[Any], ...] = ()


def _key_name(key: web.AppKey[Any]) -> str:
    return repr(key).removeprefix("<AppKey(").split(",")[0].rsplit(".", 1)[-1]


def checked_contexts(app: web.Application, services: Iterable[Service]) -> list[CleanupContext]:
    """The contexts in start order, once every need is met by `app` as built or an earlier one."""
    available: set[Any] = set(app)
    contexts: list[CleanupContext] = []
    for service in services:
        missing = [key for key in service.needs if key not in available]
        if missing:
            names = ", ".join(_key_name(key) for key in missing)
            raise MissingService(
                f"cleanup context {service.name!r} needs {names}, which neither build_app nor a "
                "context listed before it sets"
            )
        available.update(service.provides)
        contexts.append(service.context)
    return contexts
