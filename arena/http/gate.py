"""The connection gate in front of aiohttp: who may connect, and whose turn it is to be served.

- At most `per_address` connections from one client address and `total` in all; more are cut as
  they arrive, before aiohttp sees them, so a connect flood costs the server little.
- An admitted connection is held by the gate until its first bytes arrive: only then does aiohttp
  make its request handler (an object, a task and a timer each). A connection that sends nothing
  costs its socket and the gate, nothing more.
- At most `in_service` connections of one address have their first request in service at once
  (from its first bytes until the app answered it; a websocket upgrade or a Socket.IO long poll,
  which mostly wait, until the app starts on them): the others wait in the gate, unread, for
  their turn. On one event loop every request in service is work each turn of the loop does
  before it comes back to anyone else: a flood from a few addresses put hundreds of requests
  ahead of everyone else's, a few from each address is all it can put there now.
- At most `pending` admitted connections that have not sent a request yet, from all addresses
  together: when another one opens, the oldest of them is cut; and each has `header_timeout_s`
  from when it opened to send its first request's headers (one timer for all, the oldest first).
"""

from __future__ import annotations

import asyncio
import logging
from collections import Counter, deque
from collections.abc import Callable
from typing import cast

from aiohttp.web_protocol import RequestHandler

_LOGGER = logging.getLogger(__name__)

HEADER_TIMEOUT_S = 5.0
PENDING_CAP = 1024  # connections that have not sent a request yet, all addresses together
IN_SERVICE_PER_ADDRESS = 8  # first requests of one address's connections served at once


def peer_address(transport: asyncio.BaseTransport) -> str:
    """The client address of a connection ("?" when the socket has none)."""
    peer = transport.get_extra_info("peername")
    return str(peer[0]) if isinstance(peer, tuple) and peer else "?"


class ConnectionGuard:
    """Counts open HTTP connections per client address, those with no request yet and those in
    service; cuts those that have sent no request `header_timeout_s` after they opened."""

    def __init__(
        self,
        per_address: int,
        total: int,
        pending: int = PENDING_CAP,
        header_timeout_s: float = HEADER_TIMEOUT_S,
        in_service: int = IN_SERVICE_PER_ADDRESS,
    ) -> None:
        """Allow `per_address` connections from one address, `total` in all, `pending` of them
        waiting for their first request (each at most `header_timeout_s`), and `in_service` of
        one address's first requests served at once."""
        self.per_address = per_address
        self.total = total
        self.pending_cap = pending
        self.header_timeout_s = header_timeout_s
        self.in_service_cap = in_service
        self._by_address: Counter[str] = Counter()
        self._admitted: dict[asyncio.Transport, str] = {}
        # Oldest first: the transport and the loop time its header deadline falls at.
        self._pending: dict[asyncio.Transport, float] = {}
        self._deadline_timer: asyncio.TimerHandle | None = None
        self._in_service: dict[asyncio.Transport, str] = {}
        self._serving: Counter[str] = Counter()
        self._turns: dict[str, deque[Gate]] = {}  # connections waiting for their turn
        # The connection of each handler aiohttp made (a handler forgets its transport when it
        # closes it, before it tells the server the connection is lost).
        self._handlers: dict[RequestHandler, asyncio.Transport] = {}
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

    @property
    def waiting(self) -> int:
        """Connections with bytes sent, waiting for their address's turn."""
        return sum(len(queue) for queue in self._turns.values())

    def in_service(self, address: str) -> int:
        """First requests of `address`'s connections in service now."""
        return self._serving[address]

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

    def admit(self, transport: asyncio.Transport, address: str) -> None:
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

    def take_turn(self, gate: Gate, address: str) -> bool:
        """Whether `gate`'s connection may be served now; if not it waits its turn (FIFO)."""
        if self._serving[address] < self.in_service_cap:
            return True
        self._turns.setdefault(address, deque()).append(gate)
        return False

    def serving(self, transport: asyncio.Transport, address: str, handler: RequestHandler) -> None:
        """The connection's first request is in service from now on, by `handler`."""
        self._in_service[transport] = address
        self._serving[address] += 1
        self._handlers[handler] = transport

    def started(self, handler: RequestHandler) -> None:
        """The handler's connection sent a request: no longer pending."""
        self._pending.pop(self._handlers.get(handler), None)  # type: ignore[arg-type]

    def answered(self, handler: RequestHandler) -> None:
        """The handler answered (or began a websocket): its connection's turn is over."""
        self._served(self._handlers.get(handler))

    def handler_lost(self, handler: RequestHandler) -> None:
        """The handler's connection closed: uncount it."""
        self.release(self._handlers.pop(handler, None))

    def _served(self, transport: asyncio.Transport | None) -> None:
        """The connection's first request was answered (or the connection closed): the next
        connection of its address waiting for a turn is served."""
        address = self._in_service.pop(transport, None)  # type: ignore[arg-type]
        if address is None:
            return
        _uncount(self._serving, address)
        queue = self._turns.get(address)
        while queue:
            if queue.popleft().resume():
                break
        if queue is not None and not queue:
            del self._turns[address]

    def release(self, transport: asyncio.Transport | None) -> None:
        """A connection closed: uncount it (if it was admitted)."""
        self._pending.pop(transport, None)  # type: ignore[arg-type]
        self._served(transport)
        address = self._admitted.pop(transport, None)  # type: ignore[arg-type]
        if address is not None:
            _uncount(self._by_address, address)

    def close(self) -> None:
        """Stop the header deadline timer."""
        if self._deadline_timer is not None:
            self._deadline_timer.cancel()
            self._deadline_timer = None


def _uncount(counter: Counter[str], address: str) -> None:
    """One less for `address`; no entry left at zero."""
    counter[address] -= 1
    if counter[address] <= 0:
        del counter[address]


class Gate(asyncio.Protocol):
    """The first protocol of every connection: cuts it over the caps, or holds it until its
    first bytes and its address's turn, then hands it to aiohttp's request handler."""

    __slots__ = ("_address", "_data", "_guard", "_make_handler", "_transport")

    def __init__(self, make_handler: Callable[[], RequestHandler], guard: ConnectionGuard) -> None:
        """Judge connections with `guard`; `make_handler` makes aiohttp's handler for one."""
        self._make_handler = make_handler
        self._guard = guard
        self._transport: asyncio.Transport | None = None
        self._address = ""
        self._data = b""

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        """Cut a connection the guard refuses; hold an admitted one (nothing of aiohttp yet)."""
        stream = cast(asyncio.Transport, transport)  # uvloop's is not asyncio's class
        address = peer_address(stream)
        if not self._guard.allows(address):
            stream.abort()  # nothing of aiohttp was made for it
            return
        self._transport = stream
        self._address = address
        self._guard.admit(stream, address)

    def data_received(self, data: bytes) -> None:
        """The first bytes: served now, or unread until the address's turn comes."""
        if self._transport is None or self._data:
            return
        if self._guard.take_turn(self, self._address):
            self._hand_over(data)
        else:
            self._data = data
            self._transport.pause_reading()

    def resume(self) -> bool:
        """The address's turn: serve the connection (False when it has closed meanwhile)."""
        transport = self._transport
        if transport is None or transport.is_closing():
            return False
        transport.resume_reading()
        self._hand_over(self._data)
        self._data = b""
        return True

    def _hand_over(self, data: bytes) -> None:
        """From now on aiohttp's request handler serves the connection."""
        transport = self._transport
        assert transport is not None
        self._transport = None
        handler = self._make_handler()
        self._guard.serving(transport, self._address, handler)
        transport.set_protocol(handler)
        handler.connection_made(transport)
        handler.data_received(data)

    def eof_received(self) -> bool | None:
        """The client closed before it was served: close too."""
        return None

    def connection_lost(self, exc: BaseException | None) -> None:
        """Closed before it was served: uncount it (its turn, if it waits, is skipped)."""
        if self._transport is not None:
            self._guard.release(self._transport)
            self._transport = None
            self._data = b""
