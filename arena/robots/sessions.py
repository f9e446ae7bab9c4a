"""Sessions: pool ports handed out on the main port, waiting (briefly) to be claimed."""

from __future__ import annotations

import asyncio
import logging
import secrets
from dataclasses import dataclass

from arena.robots.ports import PortPool

_LOGGER = logging.getLogger("arena.robots.gateway")


@dataclass(frozen=True)
class Session:
    """A port handed out to a robot and not yet claimed on it."""

    session_id: str
    robot: str
    port: int
    peer: str  # the address that asked for it: only that address may claim it
    expiry: asyncio.TimerHandle


class SessionTable:
    """Owns the ports of unclaimed sessions; an unclaimed port returns to the pool on expiry."""

    def __init__(self, pool: PortPool, timeout_s: float) -> None:
        """Sessions take their ports from `pool` and expire after `timeout_s`."""
        self._pool = pool
        self._timeout_s = timeout_s
        self._sessions: dict[str, Session] = {}

    def __len__(self) -> int:
        """How many sessions wait to be claimed."""
        return len(self._sessions)

    def issue(self, robot: str, peer: str) -> Session | None:
        """A new session of `robot` for `peer` (replacing an unclaimed one); None when no port
        is free."""
        self.drop_robot(robot)
        port = self._pool.acquire()
        if port is None:
            return None
        session_id = secrets.token_hex(16)
        expiry = asyncio.get_running_loop().call_later(self._timeout_s, self._expire, session_id)
        session = Session(session_id, robot, port, peer, expiry)
        self._sessions[session_id] = session
        return session

    def pending_peer(self, robot: str) -> str | None:
        """The address an unclaimed session of `robot` was issued to, if there is one."""
        return next((s.peer for s in self._sessions.values() if s.robot == robot), None)

    def claim(self, session_id: str | None, robot: str, port: int, peer: str) -> Session | None:
        """Take the session if robot, port and address match; its port then belongs to the
        caller."""
        session = self._sessions.get(session_id or "")
        if session is None or (session.robot, session.port, session.peer) != (robot, port, peer):
            return None
        session.expiry.cancel()
        del self._sessions[session.session_id]
        return session

    def drop_robot(self, robot: str) -> None:
        """Forget `robot`'s unclaimed sessions and free their ports."""
        for session in [s for s in self._sessions.values() if s.robot == robot]:
            self._drop(session)

    def clear(self) -> None:
        """Forget every session (shutdown)."""
        for session in list(self._sessions.values()):
            self._drop(session)

    def _expire(self, session_id: str) -> None:
        """Timer callback: the session went unclaimed in time, so drop it and free its port."""
        session = self._sessions.get(session_id)
        if session is not None:
            _LOGGER.info("session of %s on port %d expired", session.robot, session.port)
            self._drop(session)

    def _drop(self, session: Session) -> None:
        """Cancel a session's timer, forget it and return its port to the pool."""
        session.expiry.cancel()
        if self._sessions.pop(session.session_id, None) is not None:
            self._pool.release(session.port)
