"""The HTTP runner of `arena serve`: connection caps, a header deadline and a short shutdown.

- A connection has HEADER_TIMEOUT_S from when it opens to send its first request's headers (one
  timer for all connections, the oldest first), and HEADER_TIMEOUT_S after each answer for the
  next (aiohttp's keep-alive timer).
- At most `per_address` connections from one client address, and in all a number that leaves
  file descriptors for everything else (databases, cameras, robots, /health); more are cut as
  they arrive, before aiohttp sees them, so a connect flood costs the server little.
- A gate protocol judges each connection and keeps the admitted ones until their first bytes
  arrive: only then does aiohttp make its request handler (an object, a task and a timer each).
  A connection that sends nothing costs its socket and the gate, nothing more.
- At most `pending` admitted connections that have not sent a request yet, from all addresses
  together: when another one opens, the oldest of them is cut. A real client sends its request as
  soon as it connects; connections held open from many addresses cannot pile up memory.
- A request answered before its body was read lingers LINGER_S at most, not aiohttp's 10 s, and
  not at all once its client has closed the connection.
- Shutdown gives open requests SHUTDOWN_TIMEOUT_S, then cancels them.
"""

from __future__ import annotations

import asyncio
import logging
import resource
from collections import Counter
from typing import Any

from aiohttp import web
from aiohttp.streams import StreamReader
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
    """Counts open HTTP connections per client address and those with no request yet; cuts
    those that have sent no request HEADER_TIMEOUT_S after they opened."""

    def __init__(
        self,
        per_address: int,
        total: int,
        pending: int = PENDING_CAP,
        header_timeout_s: float = HEADER_TIMEOUT_S,
    ) -> None:
        """Allow `per_address` connections from one address, `total` in all, and `pending` of
        them waiting for their first request, each at most `header_timeout_s`."""
        self.per_address = per_address
        self.total = total
        self.pending_cap = pending
        self.header_timeout_s = header_timeout_s
        self._by_address: Counter[str] = Counter()
        self._admitted: dict[asyncio.BaseTransport, str] = {}
        # Oldest first: the transport and the loop time its header deadline falls at.
        self._pending: dict[asyncio.BaseTransport, float] = {}
        self._deadline_timer: asyncio.TimerHandle | None = None
        self.refused = 0
        self.evicted = 0
        self.timed_out = 0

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

    def admit(self, transport: asyncio.BaseTransport, address: str) -> None:
        """Count an admitted connection as pending; cut the oldest pending one over the cap."""
        self._by_address[address] += 1
        self._admitted[transport] = address
        loop = asyncio.get_running_loop()
        self._pending[transport] = loop.time() + self.header_timeout_s
        if self._deadline_timer is None:
            self._deadline_timer = loop.call_at(self._pending[transport], self._cut_overdue)
        if len(self._pending) > self.pending_cap:
            oldest = next(iter(self._pending))
            del self._pending[oldest]
            oldest.abort()  # connection_lost (release) follows
            self.evicted += 1
            if self.evicted == 1 or self.evicted % 1000 == 0:
                _LOGGER.warning(
                    "HTTP connection cut: more than %d open without a request (%d cut so far)",
                    self.pending_cap,
                    self.evicted,
                )

    def _cut_overdue(self) -> None:
        """Cut the pending connections past their header deadline; wait for the next one."""
        self._deadline_timer = None
        loop = asyncio.get_running_loop()
        now = loop.time()
        while self._pending:
            transport, deadline = next(iter(self._pending.items()))
            if deadline > now:
                self._deadline_timer = loop.call_at(deadline, self._cut_overdue)
                return
            del self._pending[transport]
            transport.abort()
            self.timed_out += 1

    def started(self, transport: asyncio.BaseTransport | None) -> None:
        """The connection sent a request: no longer pending."""
        self._pending.pop(transport, None)  # type: ignore[arg-type]

    def release(self, transport: asyncio.BaseTransport | None) -> None:
        """A connection closed: uncount it (if it was admitted)."""
        self._pending.pop(transport, None)  # type: ignore[arg-type]
        address = self._admitted.pop(transport, None)  # type: ignore[arg-type]
        if address is None:
            return
        self._by_address[address] -= 1
        if self._by_address[address] <= 0:
            del self._by_address[address]

    def close(self) -> None:
        """Stop the header deadline timer."""
        if self._deadline_timer is not None:
            self._deadline_timer.cancel()
            self._deadline_timer = None


class _Gate(asyncio.Protocol):
    """The first protocol of every connection: cuts it over the caps, or holds it until its
    first bytes and then hands it to aiohttp."""

    __slots__ = ("_guard", "_server", "_transport")

    def __init__(self, server: web.Server, guard: ConnectionGuard) -> None:
        """Judge connections for `server` with `guard`."""
        self._server = server
        self._guard = guard
        self._transport: asyncio.Transport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        """Cut a connection the guard refuses; hold an admitted one (nothing of aiohttp yet)."""
        address = _peer_address(transport)
        if not self._guard.allows(address):
            transport.abort()  # nothing of aiohttp was made for it
            return
        self._transport = transport  # type: ignore[assignment]
        self._guard.admit(transport, address)

    def data_received(self, data: bytes) -> None:
        """The first bytes: from now on aiohttp's request handler serves the connection."""
        transport = self._transport
        if transport is None:
            return
        self._transport = None
        handler = self._server()
        transport.set_protocol(handler)
        handler.connection_made(transport)
        handler.data_received(data)

    def eof_received(self) -> bool | None:
        """The client closed without sending anything: close too."""
        return None

    def connection_lost(self, exc: BaseException | None) -> None:
        """Closed before it sent anything: uncount it."""
        if self._transport is not None:
            self._guard.release(self._transport)
            self._transport = None


class GuardedRunner(web.AppRunner):
    """`web.AppRunner` whose sites accept connections through a ConnectionGuard."""

    def __init__(
        self,
        app: web.Application,
        *,
        per_address: int,
        total: int,
        pending: int = PENDING_CAP,
        linger_s: float = LINGER_S,
    ) -> None:
        """Run `app` with the header deadline, the caps, the short linger and shutdown."""
        super().__init__(
            app,
            handle_signals=False,
            access_log=None,
            keepalive_timeout=HEADER_TIMEOUT_S,
            lingering_time=linger_s,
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
        """The app's server, its connection and request bookkeeping reported to the guard, and
        the linger of an answered request ended when its client leaves."""
        server = await super()._make_server()
        lost, make_request = server.connection_lost, server.request_factory
        handle = server.request_handler
        guard = self.guard
        # Connections whose last request was answered with its body unread: aiohttp lingers
        # reading that body (LINGER_S), and would go on after the client has gone, keeping the
        # handler and its buffers: a flood of refused bodies piled them up by the thousand.
        unread: dict[RequestHandler, StreamReader] = {}

        async def request_handler(request: web.BaseRequest) -> web.StreamResponse:
            """The app's answer; remember a body left unread."""
            try:
                return await handle(request)
            finally:
                if not request.content.is_eof():
                    unread[request.protocol] = request.content

        def connection_lost(handler: RequestHandler, exc: BaseException | None = None) -> None:
            """Uncount the connection, end a linger on it, then let aiohttp forget it (the
            handler still has its transport here: aiohttp drops it after telling the server)."""
            guard.release(handler.transport)
            body = unread.pop(handler, None)
            if body is not None:
                body.feed_eof()  # nothing more will come: the linger ends now
            lost(handler, exc)

        def request_factory(message: Any, payload: Any, protocol: Any, *args: Any) -> Any:
            """A request arrived on `protocol`'s connection: it is no longer pending."""
            guard.started(protocol.transport)
            unread.pop(protocol, None)
            return make_request(message, payload, protocol, *args)

        server.connection_lost = connection_lost  # type: ignore[method-assign]
        server.request_factory = request_factory
        server.request_handler = request_handler
        return server

    async def cleanup(self) -> None:
        """Stop the guard's timer, then aiohttp's cleanup."""
        self.guard.close()
        await super().cleanup()


def connection_budget(open_file_limit: int) -> int:
    """How many HTTP connections may be open at once under `open_file_limit` descriptors."""
    return max(64, open_file_limit - FD_RESERVE)
