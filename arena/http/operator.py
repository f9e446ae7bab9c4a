"""The operator's sign-in: `/operator`, `POST /api/operator/login|logout`, `GET /api/operator/session`."""

from __future__ import annotations

import json
import logging
import math

from aiohttp import web
from aiohttp_session import get_session, new_session

from arena.access.auth import HOW_TO_SET, SESSION_KEY, OperatorAuth
from arena.access.limits import Slot
from arena.http.static import OPERATOR_PAGE, WEB_DIR, html_page
from arena.jsonapi import is_text, json_error, read_body

_LOGGER = logging.getLogger(__name__)

MAX_LOGIN_BYTES = 1024


async def operator_page(request: web.Request) -> web.Response:
    """The operator console: a login form until signed in (web/operator/)."""
    return await html_page(WEB_DIR / OPERATOR_PAGE)


async def _password_of(request: web.Request) -> str:
    """The password of a login body `{"password": "..."}`, or a 4xx saying what is wrong."""
    if request.content_type != "application/json":
        raise json_error(web.HTTPUnsupportedMediaType, 'send {"password": ...} as application/json')
    raw = await read_body(request, MAX_LOGIN_BYTES, web.HTTPBadRequest)
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        data = None
    password = data.get("password") if isinstance(data, dict) else None
    if not isinstance(password, str) or not 0 < len(password) <= 256 or not is_text(password):
        raise json_error(web.HTTPBadRequest, 'body must be {"password": "..."}')
    return password


class OperatorRoutes:
    """The operator's session API over the server's `OperatorAuth`."""

    def __init__(self, auth: OperatorAuth) -> None:
        self._auth = auth

    async def session_state(self, request: web.Request) -> web.Response:
        """`{"enabled": bool, "operator": bool}` (and how to set a password when none is)."""
        auth = self._auth
        body: dict[str, object] = {
            "enabled": auth.enabled,
            "operator": await auth.is_operator(request),
        }
        if not auth.enabled:
            body["help"] = HOW_TO_SET
        return web.json_response(body)

    async def login(self, request: web.Request) -> web.Response:
        """`{"password": "..."}` -> a signed session cookie; guesses are limited (OperatorAuth.limit)."""
        auth = self._auth
        if not auth.enabled:
            raise json_error(web.HTTPForbidden, HOW_TO_SET)
        address = request.remote or "?"
        guess = auth.reserve_guess(address)  # before the body is read: a burst is limited too
        if not isinstance(guess, Slot):
            raise json_error(
                web.HTTPTooManyRequests,
                "too many wrong passwords; try again later",
                {"Retry-After": str(math.ceil(guess))},
            )
        try:
            password = await _password_of(request)
        except BaseException:  # a refused body, a timeout, a client gone: no password was tried
            auth.limit.release(guess)
            raise
        token = auth.login(guess, password)
        if token is None:
            _LOGGER.warning("operator login from %s: wrong password", address)
            raise json_error(web.HTTPUnauthorized, "wrong password")
        session = await get_session(request)
        auth.logout(
            session.get(SESSION_KEY)
        )  # this browser's earlier session ends, sockets and all
        session = await new_session(request)  # a fresh cookie: no session fixation
        session[SESSION_KEY] = token
        _LOGGER.info("operator signed in from %s", address)
        return web.json_response({"operator": True})

    async def logout(self, request: web.Request) -> web.Response:
        """End the operator session (the cookie is cleared, its token forgotten, its sockets closed)."""
        session = await get_session(request)
        self._auth.logout(session.get(SESSION_KEY))
        session.invalidate()
        return web.json_response({"operator": False})


def setup_operator(app: web.Application, auth: OperatorAuth) -> None:
    """Register the operator page and its API over `auth` (arena.access.auth's sessions)."""
    routes = OperatorRoutes(auth)
    app.router.add_get("/operator", operator_page)
    app.router.add_get("/api/operator/session", routes.session_state)
    app.router.add_post("/api/operator/login", routes.login)
    app.router.add_post("/api/operator/logout", routes.logout)
