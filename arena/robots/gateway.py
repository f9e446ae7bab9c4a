"""The robot gateway: main-port handshake, pool-port sessions and the live links of all robots."""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import logging
import time
from collections import Counter
from collections.abc import Awaitable, Callable
from typing import Any

from arena.config import ArenaConfig, RobotConfig
from arena.model.types import DriveCommand, OdometrySample
from arena.robots.handshake import FaultLog, HandshakeError, peer_of, read_hello
from arena.robots.link import RobotLink, RobotRecord
from arena.robots.ports import PortPool
from arena.robots.protocol import Hello, encode, error_line
from arena.robots.sessions import SessionTable
from arena.robots.state import LinkState
from arena.robots.throttle import DriveThrottle

_LOGGER = logging.getLogger(__name__)

MAX_HANDSHAKES = 64  # concurrent unfinished handshakes; more are closed at once (connect floods)
# Unfinished handshakes from one address: a flood from one host leaves room for the others.
MAX_HANDSHAKES_PER_ADDRESS = 8
SHUTDOWN_FLUSH_S = 0.5


class RobotGateway:
    """Owns the main port, the port pool, the sessions and one RobotRecord per configured robot."""

    def __init__(
        self,
        config: ArenaConfig,
        on_odometry: Callable[[OdometrySample], None],
        on_link_state: Callable[[LinkState], None],
        clock: Callable[[], float] = time.monotonic,
        on_drive_sent: Callable[[DriveCommand], None] | None = None,
    ) -> None:
        """Prepare (not yet listen) the gateway of `config`'s robots."""
        self._config = config.gateway
        self._on_odometry = on_odometry
        self._on_link_state = on_link_state
        self._on_drive_sent = on_drive_sent
        self._clock = clock
        self._records = {r.name: RobotRecord(r) for r in config.robots}
        self._throttles = {
            name: DriveThrottle(self._config.drive_hz, self._sender(name), clock)
            for name in self._records
        }
        self.pool = PortPool(range(self._config.pool_first, self._config.pool_last + 1))
        self.sessions = SessionTable(self.pool, self._config.handshake_timeout_s)
        self._servers: list[asyncio.Server] = []
        self._handshakes = 0
        self._handshakes_by_peer: Counter[str] = Counter()
        self._fault_log = FaultLog()
        self.running = False
        self.halted = False

    # ----- lifecycle ------------------------------------------------------------------------

    async def start(self) -> None:
        """Listen on the main port and every pool port (a pool port that is taken is skipped)."""
        host = self._config.host
        self._servers.append(
            await asyncio.start_server(self._serve_main, host, self._config.main_port)
        )
        for port in self.pool.ports:
            try:
                server = await asyncio.start_server(self._pool_handler(port), host, port)
            except OSError as err:
                _LOGGER.warning("pool port %d unavailable, left out: %s", port, err)
                self.pool.remove(port)
                continue
            self._servers.append(server)
        self.running = True
        _LOGGER.info(
            "robot gateway on %s:%d, %d pool ports", host, self._config.main_port, self.pool.size
        )
        for warning in tokenless_warnings(host, [r.config for r in self._records.values()]):
            _LOGGER.warning("%s", warning)

    async def stop(self) -> None:
        """Send `stop` to every robot, let it reach them, then close every socket."""
        self.running = False
        for throttle in self._throttles.values():
            throttle.cancel()
        links = [r.link for r in self._records.values() if r.link is not None]
        for link in links:
            link.send({"type": "stop"})
        await asyncio.gather(*(link.flush(SHUTDOWN_FLUSH_S) for link in links))
        for server in self._servers:
            server.close()
        for link in links:
            link.close("server shutdown")
        self.sessions.clear()
        for server in self._servers:
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(1.0):
                    await server.wait_closed()
        self._servers.clear()

    # ----- commands -------------------------------------------------------------------------

    def drive(self, robot: str, left: float, right: float, ttl_s: float = 0.3) -> int | None:
        """Send wheel speeds (rad/s, clamped to the robot's maximum).

        Commands are paced to `drive_hz` per robot: one that comes too soon waits for the next
        slot and is replaced by any newer one. Returns the command's sequence number, or None
        when the robot is not connected or an emergency stop is in force.
        """
        record = self._record(robot)
        if self.halted:
            return None
        now = self._clock()
        message = record.drive_message(left, right, ttl_s, now)
        if record.link is None or not self._throttles[robot].submit(message, now + ttl_s):
            return None
        seq: int = message["seq"]
        return seq

    def _sender(self, robot: str) -> Callable[[dict[str, Any]], bool]:
        """The function that writes one message to `robot`'s current link."""

        def send(message: dict[str, Any]) -> bool:
            """Write `message` to the robot's link; False when it is not connected."""
            link = self._records[robot].link
            sent = link.send(message) if link is not None else False
            if sent and self._on_drive_sent is not None and message.get("type") == "drive":
                self._on_drive_sent(
                    DriveCommand(
                        robot, message["left"], message["right"], message["ttl_s"], self._clock()
                    )
                )
            return sent

        return send

    def stop_robot(self, robot: str) -> bool:
        """Tell one robot to stop now; False if it is not connected."""
        record = self._record(robot)
        record.drive = None
        self._throttles[robot].cancel()
        return record.link.send({"type": "stop"}) if record.link is not None else False

    def stop_all(self, latch: bool = True) -> int:
        """Operator emergency stop: `stop` to every connected robot; returns how many got it.

        With `latch` every later drive command is refused until `resume()`.
        """
        self.halted = self.halted or latch
        return sum(self.stop_robot(name) for name in self._records)

    def resume(self) -> None:
        """Lift an emergency stop: drive commands are accepted again."""
        self.halted = False

    def disconnect(self, robot: str, reason: str = "closed by the operator") -> bool:
        """Close a robot's link (it will reconnect); False if it was not connected."""
        link = self._record(robot).link
        if link is None:
            return False
        link.close(reason)
        return True

    def pen(self, robot: str, down: bool) -> bool:
        """Lower or lift a drawing robot's pen (remembered for when it rejoins)."""
        record = self._record(robot)
        record.pen_down = bool(down)
        link = record.link
        return link.send({"type": "pen", "down": record.pen_down}) if link is not None else False

    @property
    def faults(self) -> Counter[str]:
        """How many faults of each kind (bad_line, handshake_timeout, busy, ...) were seen."""
        return self._fault_log.counts

    @property
    def pending_handshakes(self) -> int:
        """Connections that have not finished their handshake yet."""
        return self._handshakes

    @property
    def main_port(self) -> int:
        """The configured main port."""
        return self._config.main_port

    def link_state(self, robot: str) -> LinkState:
        """The link state of one robot."""
        return self._record(robot).state()

    @property
    def links(self) -> dict[str, LinkState]:
        """A snapshot of every configured robot's link state."""
        return {name: record.state() for name, record in self._records.items()}

    def _record(self, robot: str) -> RobotRecord:
        """The record of a configured robot; KeyError if there is none by that name."""
        record = self._records.get(robot)
        if record is None:
            raise KeyError(f"unknown robot {robot!r}")
        return record

    # ----- main port ------------------------------------------------------------------------

    async def _serve_main(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        """Handshake step 1-2: hello with name and token -> assign a port and a session."""
        peer = peer_of(writer)
        if not self._begin_handshake(writer, peer):
            return
        try:
            hello = await read_hello(reader, self._config.handshake_timeout_s)
            record = self._check_robot(hello)
            answer = self._assign(record, peer)
            writer.write(encode(answer))
        except HandshakeError as err:
            self._fault_log.note(peer, err.kind, str(err))
            writer.write(error_line(str(err)))
        except (ConnectionError, OSError) as err:
            self._fault_log.note(peer, "connection_error", str(err))
        finally:
            await self._end_handshake(writer, peer)

    def _check_robot(self, hello: Hello) -> RobotRecord:
        """Validate a main-port hello: known robot, right token, not connected already."""
        record = self._records.get(hello.robot)
        if record is None:
            raise HandshakeError("unknown_robot", f"unknown robot {hello.robot!r}")
        expected = record.config.token
        if expected is not None and not hmac.compare_digest(
            (hello.token or "").encode(), expected.encode()
        ):
            raise HandshakeError("bad_token", f"bad token for robot {hello.robot!r}")
        link = record.link
        if link is not None and link.alive(self._clock()):
            raise HandshakeError("already_connected", f"robot {hello.robot!r} is still connected")
        return record

    def _assign(self, record: RobotRecord, peer: str) -> dict[str, Any]:
        """Issue a session on a free pool port, for `peer` only, and build the assign reply.

        Fails if the pool is full, or if another address is in the middle of joining as this
        robot (its offer is not taken away; it expires unclaimed after the handshake timeout).
        """
        waiting = self.sessions.pending_peer(record.name)
        if waiting is not None and waiting != peer:
            raise HandshakeError(
                "joining_elsewhere", f"robot {record.name!r} is joining from another address"
            )
        if record.link is not None:  # dead but not yet noticed: the new connection replaces it
            record.link.close("replaced by a new connection")
        session = self.sessions.issue(record.name, peer)
        if session is None:
            raise HandshakeError("pool_full", "no free robot port, try again later")
        return {"type": "assign", "port": session.port, "session": session.session_id}

    # ----- pool ports -----------------------------------------------------------------------

    def _pool_handler(
        self, port: int
    ) -> Callable[[asyncio.StreamReader, asyncio.StreamWriter], Awaitable[None]]:
        """Make the connection callback of one pool port's server."""

        async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
            """Hand a connection on this pool port to the gateway's pool handshake."""
            await self._serve_pool(port, reader, writer)

        return serve

    async def _serve_pool(
        self, port: int, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> None:
        """Handshake step 3: hello with the session -> welcome, then serve the link."""
        peer = peer_of(writer)
        if not self._begin_handshake(writer, peer):
            return
        try:
            hello = await read_hello(reader, self._config.handshake_timeout_s)
            session = self.sessions.claim(hello.session, hello.robot, port, peer)
            if session is None:
                raise HandshakeError("no_session", f"no session for {hello.robot!r} on port {port}")
        except HandshakeError as err:
            self._fault_log.note(peer, err.kind, str(err))
            writer.write(error_line(str(err)))
            await self._end_handshake(writer, peer)
            return
        except (ConnectionError, OSError) as err:
            self._fault_log.note(peer, "connection_error", str(err))
            await self._end_handshake(writer, peer)
            return
        # The session's port now belongs to the link, which releases it when it closes.
        self._uncount_handshake(peer)
        record = self._records[session.robot]
        if record.link is not None:
            record.link.close("replaced by a new connection")
        link = RobotLink(
            record,
            reader,
            writer,
            port,
            heartbeat_s=self._config.heartbeat_s,
            link_timeout_s=self._config.link_timeout_s,
            clock=self._clock,
            on_odometry=self._on_odometry,
            on_state=self._publish,
            on_closed=self._link_closed,
            on_fault=lambda kind, reason: self._fault_log.note(peer, kind, reason, record.name),
        )
        record.link = link
        record.connects += 1
        _LOGGER.info("robot %s connected from %s on port %d", record.name, peer, port)
        link.send({"type": "welcome", "heartbeat_s": self._config.heartbeat_s})
        self._resend_state(record)
        self._publish(record)
        await link.run()

    def _resend_state(self, record: RobotRecord) -> None:
        """A rejoining robot gets its pen state and its still-running drive command back."""
        link = record.link
        assert link is not None
        if record.pen_down is not None:
            link.send({"type": "pen", "down": record.pen_down})
        command = record.drive
        remaining = command.until - self._clock() if command is not None else 0.0
        if command is not None and remaining > 0.05:
            link.send(record.drive_message(command.left, command.right, remaining, self._clock()))

    def _link_closed(self, link: RobotLink) -> None:
        """Detach a closed link from its robot, free its port and publish the new state."""
        record = link.record
        if record.link is link:
            record.link = None
            self._throttles[record.name].cancel()
        self.pool.release(link.port)
        self._publish(record)

    def _publish(self, record: RobotRecord) -> None:
        """Report a robot's link state to the callback, logging its failures."""
        try:
            self._on_link_state(record.state())
        except Exception:
            _LOGGER.exception("link state callback failed")

    # ----- shared handshake plumbing --------------------------------------------------------

    def _begin_handshake(self, writer: asyncio.StreamWriter, peer: str) -> bool:
        """Count a new handshake; close the connection instead if too many are pending (from
        everyone, or from this address) or the gateway is stopping."""
        if (
            self._handshakes >= MAX_HANDSHAKES
            or self._handshakes_by_peer[peer] >= MAX_HANDSHAKES_PER_ADDRESS
            or not self.running
        ):
            self._fault_log.note(peer, "busy", "too many unfinished handshakes")
            writer.transport.abort()
            return False
        self._handshakes += 1
        self._handshakes_by_peer[peer] += 1
        return True

    def _uncount_handshake(self, peer: str) -> None:
        """A handshake of `peer` is over (done or failed)."""
        self._handshakes -= 1
        self._handshakes_by_peer[peer] -= 1
        if self._handshakes_by_peer[peer] <= 0:
            del self._handshakes_by_peer[peer]

    async def _end_handshake(self, writer: asyncio.StreamWriter, peer: str) -> None:
        """Uncount a handshake, flush its last reply briefly and close the connection."""
        self._uncount_handshake(peer)
        with contextlib.suppress(TimeoutError, ConnectionError, OSError):
            async with asyncio.timeout(self._config.handshake_timeout_s):
                await writer.drain()
        writer.close()


def tokenless_warnings(host: str, robots: list[RobotConfig]) -> list[str]:
    """One warning per robot without a token when the gateway listens beyond this machine."""
    if _is_loopback(host):
        return []
    return [
        f"robot {r.name} has no token: anyone who can reach {host} can join as {r.name} "
        "and take its drive commands (set token in its [[robots]] table and on the robot)"
        for r in robots
        if r.token is None
    ]


def _is_loopback(host: str) -> bool:
    """Whether listening on `host` keeps the gateway on this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
