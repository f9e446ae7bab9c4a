"""The operator session: password check, login rate limit, signed cookies, checks for routes and
Socket.IO namespaces.

Sessions are aiohttp-session's EncryptedCookieStorage (Fernet: encrypted and signed) under a key
made fresh for each server process, HttpOnly and SameSite=Strict. The cookie carries a random
token; the server keeps the live tokens, so logout ends a session for good.
"""

from __future__ import annotations

import hmac
import secrets
import time
from collections.abc import Callable
from typing import Any

from aiohttp import web
from aiohttp_session import get_session
from aiohttp_session import setup as setup_sessions
from aiohttp_session.cookie_storage import EncryptedCookieStorage
from cryptography import fernet

from arena.jsonapi import json_error

COOKIE_NAME = "arena_session"
SESSION_KEY = "operator"
SESSION_MAX_AGE_S = 12 * 3600
LOGIN_FAILURES = 5  # wrong passwords from one address per LOGIN_WINDOW_S before it must wait
LOGIN_WINDOW_S = 60.0
MAX_TRACKED = 4096

HOW_TO_SET = (
    'no operator password is set: put `password = "..."` under [operator] in arena.toml '
    "or set the environment variable ARENA_OPERATOR_PASSWORD, then restart the server"
)


class OperatorAuth:
    """Who the operator is: the password, the live session tokens and failed logins per address."""

    def __init__(self, password: str | None, clock: Callable[[], float] = time.monotonic) -> None:
        """Guard the operator's routes with `password` (None: nothing operator-only is reachable)."""
        self._password = password.encode() if password else None
        self._clock = clock
        self._sessions: dict[str, float] = {}  # token -> expiry
        self._failures: dict[str, list[float]] = {}  # address -> times of wrong passwords

    @property
    def enabled(self) -> bool:
        """Whether an operator password is set."""
        return self._password is not None

    def retry_after(self, address: str) -> float:
        """Seconds `address` must wait before it may try a password again (0: it may now)."""
        now = self._clock()
        recent = [t for t in self._failures.get(address, []) if now - t < LOGIN_WINDOW_S]
        if recent:
            self._failures[address] = recent
        else:
            self._failures.pop(address, None)
        if len(recent) < LOGIN_FAILURES:
            return 0.0
        return LOGIN_WINDOW_S - (now - recent[0])

    def login(self, address: str, password: str) -> str | None:
        """A new session token when `password` is right; None (and one failure counted) if not."""
        if self._password is None:
            return None
        if hmac.compare_digest(password.encode(), self._password):
            self._forget_expired()
            token = secrets.token_urlsafe(32)
            self._sessions[token] = self._clock() + SESSION_MAX_AGE_S
            return token
        if len(self._failures) >= MAX_TRACKED:
            self._failures.clear()
        self._failures.setdefault(address, []).append(self._clock())
        return None

    def valid(self, token: Any) -> bool:
        """Whether `token` (from a session cookie) is a live operator session."""
        if not isinstance(token, str):
            return False
        expiry = self._sessions.get(token)
        return expiry is not None and expiry > self._clock()

    def logout(self, token: Any) -> None:
        """End the session of `token`."""
        if isinstance(token, str):
            self._sessions.pop(token, None)

    async def is_operator(self, request: web.Request) -> bool:
        """Whether the request carries a live operator session."""
        if not self.enabled:
            return False
        session = await get_session(request)
        return self.valid(session.get(SESSION_KEY))

    async def require(self, request: web.Request) -> None:
        """Raise a JSON 403 unless the request comes from the signed-in operator."""
        if await self.is_operator(request):
            return
        raise json_error(
            web.HTTPForbidden, "operator login required" if self.enabled else HOW_TO_SET
        )

    def _forget_expired(self) -> None:
        """Drop sessions whose time is up."""
        now = self._clock()
        for token in [t for t, expiry in self._sessions.items() if expiry <= now]:
            del self._sessions[token]


def setup_operator_sessions(app: web.Application, password: str | None) -> OperatorAuth:
    """Install the session middleware (a key made for this process); the operator state to keep."""
    storage = EncryptedCookieStorage(
        fernet.Fernet(fernet.Fernet.generate_key()),
        cookie_name=COOKIE_NAME,
        httponly=True,
        samesite="Strict",
        max_age=SESSION_MAX_AGE_S,
    )
    setup_sessions(app, storage)
    return OperatorAuth(password)
