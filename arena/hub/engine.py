"""The Socket.IO server of the app, with the limits that hostile clients make matter.

- A client the server has not heard from for `[hub] silent_client_s` (SILENT_CLIENT_S by default;
  its answer to a ping overdue) is dropped within a quarter of a second after: pings go out every
  third of it (PING_INTERVAL_S) and the answer may take the rest (PING_TIMEOUT_S) (engine.io's
  defaults, 25 s + 20 s, kept such a client, and the messages queued for it, for 45 s and more).
- A client that sends MAX_MALFORMED packets python-socketio cannot decode is disconnected; its
  errors are logged once, not as one traceback per packet.
- A client that sends a packet none of ours sends (a binary event declaring more than
  MAX_ATTACHMENTS attachments or more than MAX_ATTACHMENT_BYTES of them, a binary frame where
  a packet was due) is dropped at once, with one log line: python-socketio would buffer the
  attachments of a binary event until as many as it declared (up to 10^10) had come.
- A client that sends more than MAX_PACKETS_PER_S packets a second (sustained; bursts of that many
  pass) is disconnected: a browser sends drive events at 20 Hz, a flood would take the loop.
- A client with MAX_PENDING_EVENTS of its events still being handled is disconnected: every
  handler of ours answers at once, so more are a client that does not wait for its answers.
- A client cut for not answering pings, or dropped, loses its websocket's TCP connection at once,
  whether it connected by websocket alone or upgraded from polling (engine.io alone would wait
  up to 10 s for its close frame, which a client that does not read never sends).
- A message (a polling POST's body, a websocket frame) may be MAX_MESSAGE_BYTES at most: every
  event a browser sends is a few hundred bytes; engine.io's default, 1 MB, let a polling POST
  that declared 1 MB and sent nothing hold its request open until the body deadline.
- python-socketio and engine.io log through our loggers (and so through the log rate limit),
  not through the stream handler engine.io adds to its own logger.

Every internal of the libraries this needs is in arena.hub.engineio_compat.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from typing import Any

from aiohttp import web

from arena.config.types import HubConfig
from arena.hub.engineio_compat import (
    CheckedPacket,
    CompatSocketServer,
    ProtocolViolation,
    abort,
    is_open,
)
from arena.model.rate import TokenBucket

SILENT_CLIENT_S = HubConfig().silent_client_s  # `[hub] silent_client_s`'s default
PING_INTERVAL_S = SILENT_CLIENT_S / 3
PING_TIMEOUT_S = SILENT_CLIENT_S - PING_INTERVAL_S
MAX_MALFORMED = 10
MAX_PACKETS_PER_S = 200.0
MAX_PENDING_EVENTS = 16
MAX_MESSAGE_BYTES = 64 * 1024
MAX_ATTACHMENTS = CheckedPacket.max_attachments
MAX_ATTACHMENT_BYTES = CheckedPacket.max_attachment_bytes

_LOGGER = logging.getLogger(__name__)


def _library_logger(name: str) -> logging.Logger:
    """A logger for a library's messages: warnings and worse only."""
    logger = logging.getLogger(name)
    logger.setLevel(logging.WARNING)
    return logger


def same_origin(origin: str | None, environ: dict[str, Any]) -> bool:
    """Whether a browser's `Origin` is the server's own: scheme, host and port as the request
    came (engine.io's own check takes every aiohttp request for http, so it refused every
    browser on https)."""
    request = environ.get("aiohttp.request")
    scheme = request.scheme if request is not None else environ.get("wsgi.url_scheme", "http")
    return origin == f"{scheme}://{environ.get('HTTP_HOST', '')}"


class ArenaSocketServer(CompatSocketServer):
    """`socketio.AsyncServer(async_mode="aiohttp")` that drops liars and laggards quickly."""

    def __init__(self, silent_client_s: float = SILENT_CLIENT_S, **kwargs: Any) -> None:
        """Same-origin only (`same_origin`), fast pings (a client silent for `silent_client_s`
        is cut: a ping every third of it, the rest for its answer), quiet logs."""
        kwargs.setdefault("cors_allowed_origins", same_origin)
        kwargs.setdefault("ping_interval", silent_client_s / 3)
        kwargs.setdefault("ping_timeout", silent_client_s - silent_client_s / 3)
        kwargs.setdefault("max_http_buffer_size", MAX_MESSAGE_BYTES)
        super().__init__(
            async_mode="aiohttp",
            logger=_library_logger("arena.hub.socketio"),
            engineio_logger=_library_logger("arena.hub.engineio"),
            **kwargs,
        )
        self._malformed: Counter[str] = Counter()
        self._pending: Counter[str] = Counter()  # eio sid -> its events being handled
        self._budget: dict[str, TokenBucket] = {}  # eio sid -> its packets
        self.dropped_malformed = 0
        self.dropped_flooding = 0
        self.dropped_violating = 0

    async def receive_packet(self, eio_sid: str, data: Any) -> None:
        """Dispatch a packet; drop a client that floods, breaks the protocol or keeps sending
        undecodable packets."""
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
            await self.dispatch_packet(eio_sid, data)
        except ProtocolViolation as err:
            self.dropped_violating += 1
            _LOGGER.warning("Socket.IO client %s dropped: %s", eio_sid, err)
            await self._drop(eio_sid)
        except Exception as err:
            await self._count_malformed(eio_sid, err)

    def event_starting(self, eio_sid: str) -> bool:
        """Count one more event of the client in its handler; False (and the client dropped) when
        MAX_PENDING_EVENTS are already being handled."""
        if self._pending[eio_sid] < MAX_PENDING_EVENTS:
            self._pending[eio_sid] += 1
            return True
        if is_open(self, eio_sid):
            self.dropped_flooding += 1
            _LOGGER.warning(
                "Socket.IO client %s dropped: %d of its events still being handled",
                eio_sid,
                MAX_PENDING_EVENTS,
            )
            self.start_background_task(self._drop, eio_sid)
        return False

    def event_done(self, eio_sid: str) -> None:
        """One event of the client was handled."""
        self._pending[eio_sid] -= 1
        if self._pending[eio_sid] <= 0:
            del self._pending[eio_sid]

    async def _count_malformed(self, eio_sid: str, err: Exception) -> None:
        """One more undecodable packet: the first is logged, the MAX_MALFORMED-th drops."""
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
        bucket = self._budget.get(eio_sid)
        if bucket is None:
            bucket = self._budget[eio_sid] = TokenBucket(MAX_PACKETS_PER_S, MAX_PACKETS_PER_S, now)
        return bucket.take(now) == 0.0

    async def _drop(self, eio_sid: str) -> None:
        self._budget.pop(eio_sid, None)
        await self.drop(eio_sid)

    async def client_gone(self, eio_sid: str, reason: Any, request: web.Request | None) -> None:
        """Forget the client's counts; cut the websocket of a client that stopped answering."""
        self._malformed.pop(eio_sid, None)
        self._budget.pop(eio_sid, None)
        if reason == self.reason.PING_TIMEOUT:
            abort(request)
