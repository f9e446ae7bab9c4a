"""The HTTP runner of `arena serve`: connection caps, a header deadline and a short shutdown.

- A connection has HEADER_TIMEOUT_S to send a request's headers (from when it opens, and again
  after each answer): aiohttp's keep-alive timer, which also runs before the first request.
- At most `per_address` connections from one client address, and in all a number that leaves
  file descriptors for everything else (databases, cameras, robots, /health); more are cut at
  once, so holding thousands of sockets open costs the attacker more than the server.
- Shutdown gives open requests SHUTDOWN_TIMEOUT_S, then cancels them.
"""

from __future__ import annotations

import asyncio
import logging
import resource
from collections import Counter

from aiohttp import web
from aiohttp.web_protocol import RequestHandler

_LOGGER = logging.getLogger(__name__)

HEADER_TIMEOUT_S = 5.0
SHUTDOWN_TIMEOUT_S = 0.25
FD_RESERVE = 256  # descriptors kept free for the rest of the server


def raise_open_file_limit() -> int:
    """Raise the soft open-file limit to the hard one; return the limit now in force."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if hard == resource.RLIM_INFINITY or soft < hard:
        target = hard if hard != resource.RLIM_INFINITY else max(soft, 65536)
        try:
            resource.setrlimit(resource.RLIMIT_NOFILE, (target, hard))
            soft = target
        except (ValueError, OSError) as err:
            _LOGGER.debug("cannot raise the open-file limit: %s", err)
    return soft


class ConnectionGuard:
    """Counts open HTTP connections per client address and cuts those over the caps."""

    def __init__(self, per_address: int, total: int) -> None:
        """Allow `per_address` connections from one address and `total` in all."""
        self.per_address = per_address
        self.total = total
        self._by_address: Counter[str] = Counter()
        self._admitted: dict[RequestHandler, str] = {}
        self.refused = 0

    @property
    def open(self) -> int:
        """Connections admitted and still open."""
        return len(self._admitted)

    def admit(self, handler: RequestHandler, transport: asyncio.Transport) -> None:
        """A new connection: count it, or cut it when its address or the server is full."""
        peer = transport.get_extra_info("peername")
        address = str(peer[0]) if isinstance(peer, tuple) and peer else "?"
        if self._by_address[address] >= self.per_address or len(self._admitted) >= self.total:
            self.refused += 1
            if self.refused == 1 or self.refused % 1000 == 0:
                _LOGGER.warning(
                    "HTTP connection from %s refused: too many open (%d refused so far)",
                    address,
                    self.refused,
                )
            transport.abort()  # connection_lost follows on the next loop iteration
            return
        self._by_address[address] += 1
        self._admitted[handler] = address

    def release(self, handler: RequestHandler) -> None:
        """A connection closed: uncount it (if it was admitted)."""
        address = self._admitted.pop(handler, None)
        if address is None:
            return
        self._by_address[address] -= 1
        if self._by_address[address] <= 0:
            del self._by_address[address]


class GuardedRunner(web.AppRunner):
    """`web.AppRunner` whose server counts connections through a ConnectionGuard."""

    def __init__(self, app: web.Application, *, per_address: int, total: int) -> None:
        """Run `app` with the header deadline, the caps and the short shutdown."""
        super().__init__(
            app,
            handle_signals=False,
            access_log=None,
            keepalive_timeout=HEADER_TIMEOUT_S,
            shutdown_timeout=SHUTDOWN_TIMEOUT_S,
        )
        self.guard = ConnectionGuard(per_address, total)

    async def _make_server(self) -> web.Server:
        """The app's server, with the guard hooked into its connection bookkeeping."""
        server = await super()._make_server()
        made, lost = server.connection_made, server.connection_lost
        guard = self.guard

        def connection_made(handler: RequestHandler, transport: asyncio.Transport) -> None:
            """Register the connection with aiohttp, then let the guard judge it."""
            made(handler, transport)
            guard.admit(handler, transport)

        def connection_lost(handler: RequestHandler, exc: BaseException | None = None) -> None:
            """Uncount the connection, then let aiohttp forget it."""
            guard.release(handler)
            lost(handler, exc)

        server.connection_made = connection_made  # type: ignore[method-assign]
        server.connection_lost = connection_lost  # type: ignore[method-assign]
        return server


def connection_budget(open_file_limit: int) -> int:
    """How many HTTP connections may be open at once under `open_file_limit` descriptors."""
    return max(64, open_file_limit - FD_RESERVE)
