"""The Socket.IO server of the app, with the engine.io details that hostile clients make matter.

- Pings every PING_INTERVAL_S, and a client that has not answered within PING_TIMEOUT_S is
  dropped: a browser that stops reading is gone after about 3 s (engine.io's defaults, 25 s + 20 s,
  kept such a client, and the messages queued for it, for 45 s and more).
- A client that sends MAX_MALFORMED packets python-socketio cannot decode is disconnected; its
  errors are logged once, not as one traceback per packet.
- python-socketio and engine.io log through our loggers (and so through the log rate limit),
  not through the stream handler engine.io adds to its own logger.
"""

from __future__ import annotations

import logging
from collections import Counter
from typing import Any

import socketio

PING_INTERVAL_S = 1.0
PING_TIMEOUT_S = 2.0
MAX_MALFORMED = 10

_LOGGER = logging.getLogger(__name__)


def _library_logger(name: str) -> logging.Logger:
    """A logger for a library's messages: warnings and worse only."""
    logger = logging.getLogger(name)
    logger.setLevel(logging.WARNING)
    return logger


class ArenaSocketServer(socketio.AsyncServer):
    """`socketio.AsyncServer(async_mode="aiohttp")` that drops liars and laggards quickly."""

    def __init__(self, **kwargs: Any) -> None:
        """Same-origin only (the default `cors_allowed_origins`), fast pings, quiet logs."""
        kwargs.setdefault("ping_interval", PING_INTERVAL_S)
        kwargs.setdefault("ping_timeout", PING_TIMEOUT_S)
        super().__init__(
            async_mode="aiohttp",
            logger=_library_logger("arena.hub.socketio"),
            engineio_logger=_library_logger("arena.hub.engineio"),
            **kwargs,
        )
        self._malformed: Counter[str] = Counter()
        self.dropped_malformed = 0

    async def _handle_eio_message(self, eio_sid: str, data: Any) -> None:
        """Dispatch a packet; count the ones that cannot be decoded and drop a repeat offender."""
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
                request = self.environ.get(eio_sid, {}).get("aiohttp.request")
                await self.eio.disconnect(eio_sid)
                # engine.io forgets the client, but its websocket would wait for the peer's next
                # frame; the connection is cut (it is that client's own connection).
                transport = getattr(request, "transport", None)
                if transport is not None:
                    transport.abort()

    async def _handle_eio_disconnect(self, eio_sid: str, reason: Any) -> None:
        """Forget the client's bad-packet count with it."""
        self._malformed.pop(eio_sid, None)
        await super()._handle_eio_disconnect(eio_sid, reason)
