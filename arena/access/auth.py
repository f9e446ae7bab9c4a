"""The operator session: password check, login rate limit, signed cookies, checks for routes and
Socket.IO namespaces.

Sessions are aiohttp-session's EncryptedCookieStorage (Fernet: encrypted and signed) under a key
kept in the data directory (`cookie_key`), HttpOnly and SameSite=Strict. The cookie carries a
random token; the server keeps the live tokens (in memory), so logout, and a restart, end an
operator session for good.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import hmac
import os
import secrets
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from aiohttp import web
from aiohttp_session import get_session
from aiohttp_session import setup as setup_sessions
from aiohttp_session.cookie_storage import EncryptedCookieStorage
from cryptography import fernet

from arena.access.limits import Slot, WindowLimit
from arena.jsonapi import json_error

COOKIE_NAME = "arena_session"
COOKIE_KEY_FILE = "cookie.key"  # in the data directory (arena serve's --data-dir)
SESSION_KEY = "operator"
SESSION_MAX_AGE_S = 12 * 3600
# Password guesses in flight or wrong per LOGIN_WINDOW_S: from one address, from all together.
LOGIN_GUESSES_PER_ADDRESS = 5
LOGIN_GUESSES_OVERALL = 20
LOGIN_WINDOW_S = 60.0

HOW_TO_SET = (
    'no operator password is set: put `password = "..."` under [operator] in arena.toml '
    "or set the environment variable ARENA_OPERATOR_PASSWORD, then restart the server"
)


class OperatorAuth:
    """Who the operator is: the password, the live session tokens and the login limit."""

    def __init__(
        self,
        password: str | None,
        clock: Callable[[], float] = time.monotonic,
        limit: WindowLimit | None = None,
    ) -> None:
        """Guard the operator's routes with `password` (None: nothing operator-only is reachable)."""
        self._password = password.encode() if password else None
        self._clock = clock
        self.limit = limit or WindowLimit(
            LOGIN_GUESSES_PER_ADDRESS, LOGIN_GUESSES_OVERALL, LOGIN_WINDOW_S, clock=clock
        )
        self.max_age_s = SESSION_MAX_AGE_S
        self._sessions: dict[str, float] = {}  # token -> expiry
        self._expiry_timers: dict[str, asyncio.TimerHandle] = {}
        self._ended: list[Callable[[str], None]] = []

    @property
    def enabled(self) -> bool:
        """Whether an operator password is set."""
        return self._password is not None

    def reserve_guess(self, address: str) -> Slot | float:
        """Take a slot for one password guess from `address` before its body is read: the slot,
        or the seconds to wait (per address and from everyone)."""
        return self.limit.reserve(address)

    def login(self, guess: Slot, password: str) -> str | None:
        """A new session token when `password` is right (the guess's slot given back); None when
        it is wrong (the slot stays taken for the window)."""
        if self._password is None or not hmac.compare_digest(password.encode(), self._password):
            return None
        self.limit.release(guess)
        self._forget_expired()
        token = secrets.token_urlsafe(32)
        self._sessions[token] = self._clock() + self.max_age_s
        with contextlib.suppress(RuntimeError):  # no loop (a unit test): valid() still expires it
            loop = asyncio.get_running_loop()
            self._expiry_timers[token] = loop.call_later(self.max_age_s, self._end, token)
        return token

    def valid(self, token: Any) -> bool:
        """Whether `token` (from a session cookie) is a live operator session."""
        if not isinstance(token, str):
            return False
        expiry = self._sessions.get(token)
        return expiry is not None and expiry > self._clock()

    def logout(self, token: Any) -> None:
        """End the session of `token` (its sockets are closed by whoever subscribed)."""
        if isinstance(token, str) and token in self._sessions:
            self._end(token)

    def subscribe_ended(self, callback: Callable[[str], None]) -> Callable[[], None]:
        """Call `callback(token)` whenever a session ends (logout, a new login from the same
        browser, its time up); returns the unsubscribe."""
        self._ended.append(callback)
        return lambda: self._ended.remove(callback)

    def _end(self, token: str) -> None:
        """Forget `token` and tell the subscribers."""
        self._sessions.pop(token, None)
        timer = self._expiry_timers.pop(token, None)
        if timer is not None:
            timer.cancel()
        for callback in list(self._ended):
            callback(token)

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

    async def require_who(self, request: web.Request) -> str:
        """As `require`, and who it is for a log: the address and a tag of the session (a hash
        of its token, which itself never leaves the server)."""
        await self.require(request)
        token = (await get_session(request)).get(SESSION_KEY)
        tag = hashlib.sha256(str(token).encode()).hexdigest()[:8]
        return f"operator at {request.remote or '?'} (session {tag})"

    def _forget_expired(self) -> None:
        """End sessions whose time is up (one whose timer has not fired yet, on a slow loop)."""
        now = self._clock()
        for token in [t for t, expiry in self._sessions.items() if expiry <= now]:
            self._end(token)


def cookie_key(path: Path) -> bytes:
    """The cookies' Fernet key kept at `path` (made there, owner-only, on first use): a cookie
    stays readable across restarts, so a player who finished a game before one may still
    register it. Operator sessions end at a restart all the same: their tokens live in memory."""
    try:
        key = path.read_bytes().strip()
        fernet.Fernet(key)
        return key
    except FileNotFoundError:
        pass
    except (OSError, ValueError) as err:
        raise OSError(f"{path}: not a session key ({err}); remove it to make a new one") from None
    key = fernet.Fernet.generate_key()
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".new")
    fd = os.open(partial, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as handle:
        handle.write(key + b"\n")
    partial.replace(path)
    return key


def setup_operator_sessions(
    app: web.Application,
    password: str | None,
    *,
    secure: bool = False,
    key: bytes | None = None,
) -> OperatorAuth:
    """Install the session middleware (under `key`, or one made for this process); the operator
    state to keep.

    `secure`: the server is on HTTPS, so the cookie is marked Secure (never sent over http)."""
    storage = EncryptedCookieStorage(
        fernet.Fernet(key or fernet.Fernet.generate_key()),
        cookie_name=COOKIE_NAME,
        secure=secure,
        httponly=True,
        samesite="Strict",
        max_age=SESSION_MAX_AGE_S,
    )
    setup_sessions(app, storage)
    return OperatorAuth(password)
