"""Handshake plumbing shared by the main and pool ports: the first line, faults, logging."""

from __future__ import annotations

import asyncio
import logging
from collections import Counter

from arena.robots.protocol import MAX_LINE_BYTES, Hello, LineFramer, ProtocolError, parse_line

_LOGGER = logging.getLogger("arena.robots.gateway")

MAX_LOGGED_PEERS = 1024
# A robot sends its hello as soon as it is connected; a connection silent this long is idle.
IDLE_CUT_S = 1.0


class HandshakeError(Exception):
    """A handshake that failed; `kind` is the counter name, the message goes to the peer."""

    def __init__(self, kind: str, reason: str) -> None:
        """Create the error for counter `kind` with `reason` for the peer."""
        super().__init__(reason)
        self.kind = kind


async def read_hello(reader: asyncio.StreamReader, timeout_s: float) -> Hello:
    """The first line of a connection as a Hello, within `timeout_s` for the whole line.

    The deadline covers the line, not each read, so a peer dripping a byte at a time is cut
    off as surely as one that sends nothing; one that sends nothing at all is cut after
    IDLE_CUT_S already.
    """
    framer = LineFramer(MAX_LINE_BYTES)
    loop = asyncio.get_running_loop()
    start = loop.time()
    try:
        async with asyncio.timeout(min(timeout_s, IDLE_CUT_S)) as deadline:
            while True:
                data = await reader.read(65536)
                if not data:
                    raise HandshakeError("closed_early", "connection closed before hello")
                deadline.reschedule(start + timeout_s)
                lines = framer.feed(data)
                if lines:
                    break
    except TimeoutError:
        raise HandshakeError("handshake_timeout", "no hello within the timeout") from None
    first = lines[0]
    if first is LineFramer.OVERLONG:
        raise HandshakeError("overlong", f"line longer than {MAX_LINE_BYTES} bytes")
    assert isinstance(first, bytes)
    try:
        message = parse_line(first)
    except ProtocolError as err:
        raise HandshakeError("bad_line", str(err)) from None
    if not isinstance(message, Hello):
        raise HandshakeError("bad_line", "the first message must be hello")
    return message


class FaultLog:
    """Counts faults by kind and logs each kind once per peer, so a flood cannot flood the log."""

    def __init__(self) -> None:
        """Start with no faults."""
        self.counts: Counter[str] = Counter()
        self._logged: set[tuple[str, str]] = set()

    def note(self, peer: str, kind: str, reason: str, robot: str | None = None) -> None:
        """Count one fault of `kind` from `peer` (and log it if it is the first of its kind)."""
        self.counts[kind] += 1
        key = (peer, kind)
        if key in self._logged:
            _LOGGER.debug("robot peer %s: %s: %s", peer, kind, reason)
            return
        if len(self._logged) >= MAX_LOGGED_PEERS:
            self._logged.clear()
        self._logged.add(key)
        who = f" ({robot})" if robot is not None else ""
        _LOGGER.warning("robot peer %s%s: %s: %s", peer, who, kind, reason)


def peer_of(writer: asyncio.StreamWriter) -> str:
    """The peer's address (host only: a reconnecting robot's new source port is the same peer)."""
    info = writer.get_extra_info("peername")
    return str(info[0]) if isinstance(info, tuple) and info else "?"
