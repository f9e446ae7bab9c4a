"""One robot's live connection on its pool port: commands out, odometry in, heartbeat watchdog."""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from arena.config import RobotConfig
from arena.model.types import OdometrySample
from arena.robots.protocol import (
    MAX_LINE_BYTES,
    Hello,
    LineFramer,
    Odometry,
    Pong,
    ProtocolError,
    Status,
    encode,
    parse_line,
)
from arena.robots.state import ClockSync, LinkState

_LOGGER = logging.getLogger(__name__)

MAX_BAD_LINES = 10  # consecutive bad lines before a peer is dropped
MAX_WRITE_BUFFER = 256 * 1024  # a robot that stops reading is dropped, not buffered forever
MIN_TTL_S = 0.05
MAX_TTL_S = 2.0


@dataclass(frozen=True)
class DriveCommand:
    """The last wheel-speed command of a robot, kept so a rejoining robot gets it again."""

    left: float
    right: float
    until: float  # server clock time when its ttl runs out


class RobotRecord:
    """What the server keeps about one configured robot across its connections."""

    def __init__(self, config: RobotConfig) -> None:
        """Create the record of a robot that has not connected yet."""
        self.config = config
        self.link: RobotLink | None = None
        self.messages = 0
        self.errors = 0
        self.battery: float | None = None
        self.connects = 0
        self.last_seen: float | None = None
        self.seq = 0
        self.pen_down: bool | None = None
        self.drive: DriveCommand | None = None

    @property
    def name(self) -> str:
        """The robot's configured name."""
        return self.config.name

    def state(self) -> LinkState:
        """The current link state snapshot."""
        link = self.link
        return LinkState(
            robot=self.name,
            connected=link is not None and not link.closed,
            port=link.port if link is not None else None,
            last_seen=self.last_seen,
            rtt_ms=link.rtt_ms if link is not None else None,
            messages=self.messages,
            errors=self.errors,
            battery=self.battery,
            connects=self.connects,
            clock_offset_s=link.clock.offset if link is not None else None,
        )

    def drive_message(self, left: float, right: float, ttl_s: float, now: float) -> dict[str, Any]:
        """Clamp a command to the robot's limits, remember it and build its `drive` line."""
        if not all(math.isfinite(v) for v in (left, right, ttl_s)):
            raise ValueError("wheel speeds and ttl must be finite numbers")
        top = self.config.max_wheel_speed_rad_s
        left = max(-top, min(top, left))
        right = max(-top, min(top, right))
        ttl_s = max(MIN_TTL_S, min(MAX_TTL_S, ttl_s))
        self.seq += 1
        self.drive = DriveCommand(left, right, now + ttl_s)
        return {"type": "drive", "left": left, "right": right, "ttl_s": ttl_s, "seq": self.seq}


class RobotLink:
    """Reads and writes one robot connection; closes it on silence, garbage or a stalled reader."""

    def __init__(
        self,
        record: RobotRecord,
        reader: asyncio.StreamReader,
        writer: asyncio.StreamWriter,
        port: int,
        *,
        heartbeat_s: float,
        link_timeout_s: float,
        clock: Callable[[], float],
        on_odometry: Callable[[OdometrySample], None],
        on_state: Callable[[RobotRecord], None],
        on_closed: Callable[[RobotLink], None],
        on_fault: Callable[[str, str], None],
    ) -> None:
        """Wrap an already welcomed connection of `record`'s robot on pool `port`."""
        self.record = record
        self.port = port
        self.clock = ClockSync()
        self.rtt_ms: float | None = None
        self.closed = False
        self._reader = reader
        self._writer = writer
        self._heartbeat_s = heartbeat_s
        self._timeout_s = link_timeout_s
        self._now = clock
        self._on_odometry = on_odometry
        self._on_state = on_state
        self._on_closed = on_closed
        self._on_fault = on_fault
        self._framer = LineFramer(MAX_LINE_BYTES)
        self._bad_in_a_row = 0
        self._pings: dict[int, float] = {}
        self._ping_id = 0
        self._heartbeat: asyncio.Task[None] | None = None

    def alive(self, now: float) -> bool:
        """Whether the robot was heard from within the link timeout."""
        last = self.record.last_seen
        return not self.closed and last is not None and now - last <= self._timeout_s

    def send(self, message: dict[str, Any]) -> bool:
        """Queue one message; False when the link is closed or the robot stopped reading."""
        if self.closed:
            return False
        transport = self._writer.transport
        if transport.is_closing():
            self.close("connection lost")
            return False
        if transport.get_write_buffer_size() > MAX_WRITE_BUFFER:
            self._on_fault("stalled", "robot does not read its commands")
            self.close("write buffer full")
            return False
        self._writer.write(encode(message))
        return True

    async def flush(self, timeout_s: float) -> None:
        """Wait (bounded) until queued messages are handed to the kernel."""
        if self.closed:
            return
        try:
            async with asyncio.timeout(timeout_s):
                await self._writer.drain()
        except (TimeoutError, ConnectionError):
            pass

    def close(self, reason: str) -> None:
        """Close the connection once and tell the gateway (which frees the port)."""
        if self.closed:
            return
        self.closed = True
        _LOGGER.info("link of %s on port %d closed: %s", self.record.name, self.port, reason)
        self._writer.close()
        if self._heartbeat is not None and self._heartbeat is not asyncio.current_task():
            self._heartbeat.cancel()
        self._on_closed(self)

    async def run(self) -> None:
        """Serve the connection until it ends; never raises for anything the robot sends."""
        self.record.last_seen = self._now()
        self._heartbeat = asyncio.create_task(self._beat())
        try:
            while not self.closed:
                data = await self._reader.read(65536)
                if not data:
                    self.close("robot closed the connection")
                    break
                now = self._now()
                for line in self._framer.feed(data):
                    self._handle(line, now)
                    if self.closed:
                        break
        except (ConnectionError, OSError) as err:
            self.close(f"connection error: {err}")
        finally:
            self.close("link ended")

    def _handle(self, line: bytes | object, now: float) -> None:
        """Process one framed line from the robot: odometry, pong or status; faults otherwise."""
        record = self.record
        record.last_seen = now
        if line is LineFramer.OVERLONG:
            self._bad(f"line longer than {MAX_LINE_BYTES} bytes", "overlong")
            return
        assert isinstance(line, bytes)
        try:
            message = parse_line(line)
        except ProtocolError as err:
            self._bad(str(err), "bad_line")
            return
        if isinstance(message, Hello):
            self._bad("already welcomed; hello is only for the handshake", "bad_line")
            return
        self._bad_in_a_row = 0
        record.messages += 1
        if isinstance(message, Odometry):
            t = self.clock.to_server(message.t, now)
            sample = OdometrySample(record.name, t, message.omega_left, message.omega_right)
            try:
                self._on_odometry(sample)
            except Exception:  # a broken consumer must not cost the robot its link
                _LOGGER.exception("odometry callback failed for %s", record.name)
        elif isinstance(message, Pong):
            ping_id = message.ping_id if message.ping_id is not None else self._ping_id
            sent = self._pings.pop(ping_id, None)
            if sent is not None:
                self.rtt_ms = (now - sent) * 1000.0
        elif (
            isinstance(message, Status)
            and message.battery is not None
            and message.battery != record.battery
        ):
            record.battery = message.battery
            self._on_state(record)

    def _bad(self, reason: str, kind: str) -> None:
        """Count a bad line, tell the robot why, and drop the link after too many in a row."""
        self.record.errors += 1
        self._bad_in_a_row += 1
        self._on_fault(kind, reason)
        self.send({"type": "error", "reason": reason})
        if self._bad_in_a_row >= MAX_BAD_LINES:
            self._on_fault("dropped", "too many bad lines in a row")
            self.close("too many bad lines")

    async def _beat(self) -> None:
        """Ping every heartbeat; close when the robot has been silent past the timeout."""
        try:
            while not self.closed:
                await asyncio.sleep(self._heartbeat_s)
                now = self._now()
                last = self.record.last_seen or now
                if now - last > self._timeout_s:
                    self._on_fault("silent", f"silent for {now - last:.2f} s")
                    self.close("link timeout")
                    return
                self._ping_id += 1
                self._pings[self._ping_id] = now
                if len(self._pings) > 8:  # pongs that never came
                    del self._pings[min(self._pings)]
                self.send({"type": "ping", "id": self._ping_id})
                self._on_state(self.record)
        except asyncio.CancelledError:
            pass
