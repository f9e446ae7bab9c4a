"""The HTTP runner of `arena serve`: the connection gate, a header deadline and a short shutdown.

- Every connection passes arena/http/gate.py's gate (caps per address and in all, aiohttp's
  handler only with the first bytes, a few first requests of one address served at once, a cap
  and a deadline on connections without a request). In all, the connections leave file
  descriptors for everything else (databases, cameras, robots, /health).
- A connection has HEADER_TIMEOUT_S from when it opens to send its first request's headers (the
  gate's timer), and HEADER_TIMEOUT_S after each answer for the next (aiohttp's keep-alive timer).
- A request answered before its body was read lingers LINGER_S at most, not aiohttp's 10 s, and
  not at all once its client has closed the connection.
- Shutdown gives open requests SHUTDOWN_TIMEOUT_S, then cancels them.
- Over HTTPS a connection has HEADER_TIMEOUT_S to finish its TLS handshake (asyncio's default
  is 60 s); the gate counts it from then on, as the handshake comes before aiohttp sees it.
"""

from __future__ import annotations

import asyncio
import logging
import resource
import ssl
from typing import Any

from aiohttp import web
from aiohttp.streams import StreamReader
from aiohttp.web_protocol import RequestHandler

from arena.http.gate import HEADER_TIMEOUT_S, PENDING_CAP, ConnectionGuard, Gate

_LOGGER = logging.getLogger(__name__)

SHUTDOWN_TIMEOUT_S = 0.25
# After answering a request whose body it did not read (too large, refused), aiohttp reads on for
# this long so the client sees the answer; its default, 10 s, held the handler (and its buffers)
# that long even after the client had gone: a flood of such requests piled up 100 MB.
LINGER_S = 1.0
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
        return lambda: Gate(server, self.guard)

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
            """The app's answer (the connection's turn ends with it, or as soon as it starts
            for what mostly waits: a websocket, a Socket.IO long poll); remember a body left
            unread."""
            if request.headers.get("Upgrade", "").lower() == "websocket" or (
                request.method == "GET" and request.path.startswith("/socket.io/")
            ):
                guard.answered(request.protocol)
            try:
                return await handle(request)
            finally:
                guard.answered(request.protocol)
                if not request.content.is_eof():
                    unread[request.protocol] = request.content

        def connection_lost(handler: RequestHandler, exc: BaseException | None = None) -> None:
            """Uncount the connection, end a linger on it, then let aiohttp forget it."""
            guard.handler_lost(handler)
            body = unread.pop(handler, None)
            if body is not None:
                body.feed_eof()  # nothing more will come: the linger ends now
            lost(handler, exc)

        def request_factory(message: Any, payload: Any, protocol: Any, *args: Any) -> Any:
            """A request arrived on `protocol`'s connection: it is no longer pending."""
            guard.started(protocol)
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


class ListeningSite(web.TCPSite):
    """`web.TCPSite` with a listen backlog and, with TLS, a handshake deadline of
    HEADER_TIMEOUT_S (a connection that never says hello holds a descriptor no longer)."""

    def __init__(
        self,
        runner: web.BaseRunner,
        host: str,
        port: int,
        *,
        backlog: int,
        ssl_context: ssl.SSLContext | None = None,
    ) -> None:
        """Listen on `host`:`port`, over TLS with `ssl_context`."""
        super().__init__(runner, host, port, backlog=backlog, ssl_context=ssl_context)

    async def start(self) -> None:
        """Register with the runner and listen (aiohttp's TCPSite.start, plus the deadline)."""
        if self._ssl_context is None:
            await super().start()
            return
        await web.BaseSite.start(self)
        server = self._runner.server
        assert server is not None
        self._server = await asyncio.get_running_loop().create_server(
            server,
            self._host,
            self._port,
            ssl=self._ssl_context,
            backlog=self._backlog,
            ssl_handshake_timeout=HEADER_TIMEOUT_S,
        )
        sockets = self._server.sockets
        self._bound_port = sockets[0].getsockname()[1] if sockets else self._port
