"""Who is on the other end of a Socket.IO connection: the session tokens its handshake carried.

The handshake's aiohttp request went through the session middleware, so its signed cookie is read
here once, on connect. Only tokens are kept: whether they are still live (a seat not released, an
operator not logged out) is asked of `Seats` and `OperatorAuth` whenever it matters.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from aiohttp import web
from aiohttp_session import get_session

from arena.access.auth import SESSION_KEY as OPERATOR_KEY

PLAYER_KEY = "player"  # the seat token in the session cookie (arena.access.seats)


@dataclass(frozen=True, slots=True)
class Caller:
    """The session tokens of one connection (None: that session has none) and its address."""

    player_token: str | None = None
    operator_token: str | None = None
    address: str | None = None  # the client's IP address, as the server saw it


async def session_tokens(request: web.Request) -> Caller:
    """The tokens of a request's session cookie (a forged or unreadable cookie has none)."""
    session = await get_session(request)
    player, operator = session.get(PLAYER_KEY), session.get(OPERATOR_KEY)
    return Caller(
        player if isinstance(player, str) else None,
        operator if isinstance(operator, str) else None,
        request.remote,
    )


async def caller_of(environ: dict[str, Any] | None) -> Caller:
    """The tokens of a Socket.IO connection, from its handshake request."""
    request = (environ or {}).get("aiohttp.request")
    if not isinstance(request, web.Request):
        return Caller()
    return await session_tokens(request)
