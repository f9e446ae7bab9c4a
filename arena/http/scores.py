"""REST API for scores: `/api/highscores` and `/api/statistics`, parameters validated at entry."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TypeVar

from aiohttp import web

from arena.jsonapi import json_error
from arena.model.jsonable import to_jsonable
from arena.store import Store, StoreUnavailable

MAX_PLAYERS = 10
MAX_LIMIT = 100
D = TypeVar("D")  # a query parameter's default


class BadQuery(ValueError):
    """A query parameter that does not validate; its text is the reason."""


def _int_param(request: web.Request, name: str, default: D, low: int, high: int) -> int | D:
    """Read an integer query parameter in [low, high] or raise BadQuery."""
    values = request.query.getall(name, [])
    if len(values) > 1:
        raise BadQuery(f"{name}: given {len(values)} times")
    raw = values[0] if values else None
    if raw is None or raw == "":
        return default
    # int() alone would also take ' 5', '1_0', '١' or a 4000-digit number.
    text = raw[1:] if raw[:1] in "+-" else raw
    if not (0 < len(text) <= 12 and text.isascii() and text.isdigit()):
        raise BadQuery(f"{name}: {raw[:32]!r} is not an integer")
    value = int(raw)
    if not low <= value <= high:
        raise BadQuery(f"{name}: {value} is outside {low}..{high}")
    return value


async def high_scores(store: Callable[[], Store], request: web.Request) -> web.Response:
    """Top N scores for a player count: `?players=1&limit=10[&period=today|all]`."""
    try:
        players = _int_param(request, "players", 1, 1, MAX_PLAYERS)
        limit = _int_param(request, "limit", 10, 1, MAX_LIMIT)
    except BadQuery as err:
        raise json_error(web.HTTPBadRequest, str(err)) from None
    periods = request.query.getall("period", ["all"])
    if len(periods) > 1:
        raise json_error(web.HTTPBadRequest, f"period: given {len(periods)} times")
    period = periods[0]
    if period not in ("all", "today"):
        raise json_error(web.HTTPBadRequest, f"period: {period[:32]!r} is not 'all' or 'today'")
    try:
        rows = await store().top_scores(players, limit, today=period == "today")
    except StoreUnavailable:
        raise json_error(web.HTTPServiceUnavailable, "database unavailable") from None
    return web.json_response(
        {"players": players, "period": period, "scores": [to_jsonable(r) for r in rows]}
    )


async def statistics(store: Callable[[], Store], request: web.Request) -> web.Response:
    """Convention statistics: games played, average and highest round and score."""
    try:
        players = _int_param(request, "players", None, 1, MAX_PLAYERS)
    except BadQuery as err:
        raise json_error(web.HTTPBadRequest, str(err)) from None
    try:
        stats = await store().statistics(players)
    except StoreUnavailable:
        raise json_error(web.HTTPServiceUnavailable, "database unavailable") from None
    return web.json_response(to_jsonable(stats))


def setup_scores(app: web.Application, store: Callable[[], Store]) -> None:
    """Register the score routes over the store (made by its cleanup context: `store()` is it)."""
    app.router.add_get("/api/highscores", functools.partial(high_scores, store))
    app.router.add_get("/api/statistics", functools.partial(statistics, store))
