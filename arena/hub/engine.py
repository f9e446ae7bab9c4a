"""The Socket.IO server of the app, with the engine.io details that hostile clients make matter.

- Pings every PING_INTERVAL_S, and a client that has not answered within PING_TIMEOUT_S is
  dropped: a browser that stops reading is gone after about 3 s (engine.io's defaults, 25 s + 20 s,
  kept such a client, and the messages queued for it, for 45 s and more).
- A client that sends MAX_MALFORMED packets python-socketio cannot decode is disconnected; its
  errors are logged once, not as one traceback per packet.
- A client that sends more than MAX_PACKETS_PER_S packets a second (sustained; bursts of that many
  pass) is disconnected: a browser sends drive events at 20 Hz, a flood would take the loop.
- A client cut for not answering pings, or dropped, loses its websocket's TCP connection at once,
  whether it connected by websocket alone or upgraded from polling (engine.io alone would wait
  up to 10 s for its close frame, which a client that does not read never sends).
- A message (a polling POST's body, a websocket frame) may be MAX_MESSAGE_BYTES at most: every
  event a browser sends is a few hundred bytes; engine.io's default, 1 MB, let a polling POST
  that declared 1 MB and sent nothing hold its request open until the body deadline.
- python-socketio and engine.io log through our loggers (and so through the log rate limit),
  not through the stream handler engine.io adds to its own logger.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from typing import Any

import engineio
import socketio
from aiohttp import web

from arena.hub.engineio_compat import is_open

PING_INTERVAL_S = 1.0
PING_TIMEOUT_S = 2.0
MAX_MALFORMED = 10
MAX_PACKETS_PER_S = 200.0
MAX_MESSAGE_BYTES = 64 * 1024

_LOGGER = logging.getLogger(__name__)


def _library_logger(name: str) -> logging.Logger:
    """A logger for a library's messages: warnings and worse only."""
    logger = logging.getLogger(name)
    logger.setLevel(logging.WARNING)
    return logger


class _EngineServer(engineio.AsyncServer):
    """engine.io's server, knowing the websocket request of every session that upgraded."""

    def __init__(self, **kwargs: Any) -> None:
        """As engine.io's; `websockets` maps a session id to its upgrade request."""
        super().__init__(**kwargs)
        self.websockets: dict[str, web.Request] = {}

    async def handle_request(self, request: web.Request) -> web.StreamResponse:
        """engine.io's handler; an upgrade is recorded while its websocket is open."""
        sid = request.query.get("sid")
        if sid is None or request.query.get("transport") != "websocket":
            return await super().handle_request(request)
        self.websockets[sid] = request
        try:
            return await super().handle_request(request)
        finally:
            if self.websockets.get(sid) is request:
                del self.websockets[sid]


class ArenaSocketServer(socketio.AsyncServer):
    """`socketio.AsyncServer(async_mode="aiohttp")` that drops liars and laggards quickly."""

    def __init__(self, **kwargs: Any) -> None:
        """Same-origin only (the default `cors_allowed_origins`), fast pings, quiet logs."""
        kwargs.setdefault("ping_interval", PING_INTERVAL_S)
        kwargs.setdefault("ping_timeout", PING_TIMEOUT_S)
        kwargs.setdefault("max_http_buffer_size", MAX_MESSAGE_BYTES)
        super().__init__(
            async_mode="aiohttp",
            logger=_library_logger("arena.hub.socketio"),
            engineio_logger=_library_logger("arena.hub.engineio"),
            **kwargs,
        )
        self._malformed: Counter[str] = Counter()
        self._budget: dict[str, tuple[float, float]] = {}  # eio sid -> (packets left, at time)
        self.dropped_malformed = 0
        self.dropped_flooding = 0

    async def _handle_eio_message(self, eio_sid: str, data: Any) -> None:
        """Dispatch a packet; drop a client that floods or keeps sending undecodable packets."""
        if not is_open(self, eio_sid):
            return  # a dropped client's packets still in flight: not counted, nor dropped twice
        if not self._within_budget(eio_sid):
            if eio_sid in self._budget:
                self.dropped_flooding += 1
                _LOGGER.warning(
                    "Socket.IO client %s dropped: more than %g packets a second",
                    eio_sid,
                    MAX_PACKETS_PER_S,
                )
                await self._drop(eio_sid)
            return
        try:
            await super()._handle_eio_message(eio_sid, data)
        except Exception as err:
            self._malformed[eio_sid] += 1
            count = self._malformed[eio_sid]
            if count == 1:
                _LOGGER.warning("Socket.IO client %s sent a bad packet: %r", eio_sid, err)
            if count == MAX_MALFORMED:
                self.dropped_malformed += 1
                _LOGGER.warning(
                    "Socket.IO client %s dropped after %d bad packets", eio_sid, MAX_MALFORMED
                )
                await self._drop(eio_sid)

    def _within_budget(self, eio_sid: str) -> bool:
        """Take one packet from the client's token bucket (MAX_PACKETS_PER_S, as deep)."""
        now = time.monotonic()
        left, at = self._budget.get(eio_sid, (MAX_PACKETS_PER_S, now))
        left = min(MAX_PACKETS_PER_S, left + (now - at) * MAX_PACKETS_PER_S) - 1.0
        if left < 0:
            return False
        self._budget[eio_sid] = (left, now)
        return True

    def _engineio_server_class(self) -> type[engineio.AsyncServer]:
        """engine.io's server that knows each session's websocket."""
        return _EngineServer

    async def _drop(self, eio_sid: str) -> None:
        """Disconnect a client and cut its connection (engine.io forgets the client, but its
        websocket would wait for the peer's next frame)."""
        request = self._websocket_of(eio_sid)
        self._budget.pop(eio_sid, None)
        await self.eio.disconnect(eio_sid)
        _abort(request)

    async def _handle_eio_disconnect(self, eio_sid: str, reason: Any) -> None:
        """Forget the client's counts; cut the websocket of a client that stopped answering."""
        self._malformed.pop(eio_sid, None)
        self._budget.pop(eio_sid, None)
        request = self._websocket_of(eio_sid)
        await super()._handle_eio_disconnect(eio_sid, reason)
        if reason == self.reason.PING_TIMEOUT:
            _abort(request)

    def _websocket_of(self, eio_sid: str) -> web.Request | None:
        """The request whose connection carries the session's websocket: the upgrade of a
        polling session, or the first request of a websocket-only one (None for polling: its
        keep-alive connection may serve other requests)."""
        upgraded = self.eio.websockets.get(eio_sid)
        if upgraded is not None:
            return upgraded
        request = self.environ.get(eio_sid, {}).get("aiohttp.request")
        headers = getattr(request, "headers", None)
        if headers is not None and headers.get("Upgrade", "").lower() == "websocket":
            return request
        return None


def _abort(request: Any) -> None:
    """Cut the TCP connection under `request`, if there is one."""
    transport = getattr(request, "transport", None)
    if transport is not None:
        transport.abort()
