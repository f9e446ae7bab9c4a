"""The HTTP runner of `arena serve`: connection caps, a header deadline and a short shutdown.

- A connection has HEADER_TIMEOUT_S to send a request's headers (from when it opens, and again
  after each answer): aiohttp's keep-alive timer, which also runs before the first request.
- At most `per_address` connections from one client address, and in all a number that leaves
  file descriptors for everything else (databases, cameras, robots, /health); more are cut as
  they arrive, before aiohttp sees them (a gate protocol judges each connection and hands only
  the admitted ones to aiohttp's handler), so a connect flood costs the server little.
- At most `pending` admitted connections that have not sent a request yet, from all addresses
  together: when another one opens, the oldest of them is cut. A real client sends its request as
  soon as it connects; connections held open from many addresses cannot pile up memory.
- A request answered before its body was read lingers LINGER_S at most, not aiohttp's 10 s.
- Shutdown gives open requests SHUTDOWN_TIMEOUT_S, then cancels them.
"""

from __future__ import annotations

import asyncio
import logging
import resource
from collections import Counter
from typing import Any

from aiohttp import web
from aiohttp.web_protocol import RequestHandler

_LOGGER = logging.getLogger(__name__)

HEADER_TIMEOUT_S = 5.0
SHUTDOWN_TIMEOUT_S = 0.25
# After answering a request whose body it did not read (too large, refused), aiohttp reads on for
# this long so the client sees the answer; its default, 10 s, held the handler (and its buffers)
# that long even after the client had gone: a flood of such requests piled up 100 MB.
LINGER_S = 1.0
FD_RESERVE = 256  # descriptors kept free for the rest of the server
PENDING_CAP = 1024  # connections that have not sent a request yet, all addresses together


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


def _peer_address(transport: asyncio.BaseTransport) -> str:
    """The client address of a connection ("?" when the socket has none)."""
    peer = transport.get_extra_info("peername")
    return str(peer[0]) if isinstance(peer, tuple) and peer else "?"


class ConnectionGuard:
    """Counts open HTTP connections per client address and those with no request yet."""

    def __init__(self, per_address: int, total: int, pending: int = PENDING_CAP) -> None:
        """Allow `per_address` connections from one address, `total` in all, and `pending` of
        them waiting for their first request."""
        self.per_address = per_address
        self.total = total
        self.pending_cap = pending
        self._by_address: Counter[str] = Counter()
        self._admitted: dict[RequestHandler, str] = {}
        self._pending: dict[RequestHandler, asyncio.Transport] = {}  # oldest first
        self.refused = 0
        self.evicted = 0

    @property
    def open(self) -> int:
        """Connections admitted and still open."""
        return len(self._admitted)

    @property
    def pending(self) -> int:
        """Admitted connections that have not sent a request yet."""
        return len(self._pending)

    def allows(self, address: str) -> bool:
        """Whether a new connection from `address` fits under the caps (counts it if not)."""
        if self._by_address[address] < self.per_address and len(self._admitted) < self.total:
            return True
        self.refused += 1
        if self.refused == 1 or self.refused % 1000 == 0:
            _LOGGER.warning(
                "HTTP connection from %s refused: too many open (%d refused so far)",
                address,
                self.refused,
            )
        return False

    def admit(self, handler: RequestHandler, transport: asyncio.Transport, address: str) -> None:
        """Count an admitted connection as pending; cut the oldest pending one over the cap."""
        self._by_address[address] += 1
        self._admitted[handler] = address
        self._pending[handler] = transport
        if len(self._pending) > self.pending_cap:
            oldest = next(iter(self._pending))
            self._pending.pop(oldest).abort()  # connection_lost (release) follows
            self.evicted += 1
            if self.evicted == 1 or self.evicted % 1000 == 0:
                _LOGGER.warning(
                    "HTTP connection cut: more than %d open without a request (%d cut so far)",
                    self.pending_cap,
                    self.evicted,
                )

    def started(self, handler: RequestHandler) -> None:
        """The connection sent a request: no longer pending."""
        self._pending.pop(handler, None)

    def release(self, handler: RequestHandler) -> None:
        """A connection closed: uncount it (if it was admitted)."""
        self._pending.pop(handler, None)
        address = self._admitted.pop(handler, None)
        if address is None:
            return
        self._by_address[address] -= 1
        if self._by_address[address] <= 0:
            del self._by_address[address]


class _Gate(asyncio.Protocol):
    """The first protocol of every connection: cuts it over the caps, or hands it to aiohttp."""

    __slots__ = ("_guard", "_server")

    def __init__(self, server: web.Server, guard: ConnectionGuard) -> None:
        """Judge connections for `server` with `guard`."""
        self._server = server
        self._guard = guard

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        """Cut a connection the guard refuses; give an admitted one its aiohttp handler."""
        assert isinstance(transport, asyncio.Transport)
        address = _peer_address(transport)
        if not self._guard.allows(address):
            transport.abort()  # nothing of aiohttp was made for it
            return
        handler = self._server()
        transport.set_protocol(handler)
        handler.connection_made(transport)
        self._guard.admit(handler, transport, address)


class GuardedRunner(web.AppRunner):
    """`web.AppRunner` whose sites accept connections through a ConnectionGuard."""

    def __init__(
        self, app: web.Application, *, per_address: int, total: int, pending: int = PENDING_CAP
    ) -> None:
        """Run `app` with the header deadline, the caps and the short shutdown."""
        super().__init__(
            app,
            handle_signals=False,
            access_log=None,
            keepalive_timeout=HEADER_TIMEOUT_S,
            lingering_time=LINGER_S,
            shutdown_timeout=SHUTDOWN_TIMEOUT_S,
        )
        self.guard = ConnectionGuard(per_address, total, pending)

    @property
    def server(self) -> Any:
        """The protocol factory the sites listen with: a gate in front of aiohttp's server."""
        server = self._server
        if server is None:
            return None
        return lambda: _Gate(server, self.guard)

    async def _make_server(self) -> web.Server:
        """The app's server, its connection and request bookkeeping reported to the guard."""
        server = await super()._make_server()
        lost, make_request = server.connection_lost, server.request_factory
        guard = self.guard

        def connection_lost(handler: RequestHandler, exc: BaseException | None = None) -> None:
            """Uncount the connection, then let aiohttp forget it."""
            guard.release(handler)
            lost(handler, exc)

        def request_factory(message: Any, payload: Any, protocol: Any, *args: Any) -> Any:
            """A request arrived on `protocol`'s connection: it is no longer pending."""
            guard.started(protocol)
            return make_request(message, payload, protocol, *args)

        server.connection_lost = connection_lost  # type: ignore[method-assign]
        server.request_factory = request_factory
        return server


def connection_budget(open_file_limit: int) -> int:
    """How many HTTP connections may be open at once under `open_file_limit` descriptors."""
    return max(64, open_file_limit - FD_RESERVE)
