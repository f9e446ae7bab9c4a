"""A simulated robot that speaks the real wire protocol over TCP and moves by its wheel commands."""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import random
import time
from collections.abc import Callable
from dataclasses import dataclass

from arena.model.types import Pose2D

from .physics import DriveModel, ramp, read_wheels, step

_LOGGER = logging.getLogger(__name__)

BACKOFF_FIRST_S = 0.1
BACKOFF_MAX_S = 2.0
MAX_TRACE = 200_000
TICKS_KEPT = 8  # 0.4 s of ticks at 20 Hz: more than a frame's render takes


@dataclass(frozen=True)
class ReceivedCommand:
    """A drive command as the robot received it, with its local arrival time."""

    seq: int
    left: float
    right: float
    ttl_s: float
    received_at: float


class SimRobot:
    """One simulated differential-drive robot: connects, obeys drive/stop/pen, reports odometry."""

    def __init__(
        self,
        name: str,
        server_host: str,
        main_port: int,
        *,
        token: str | None = None,
        model: DriveModel | None = None,
        start_pose: Pose2D | None = None,
        odometry_hz: float = 20.0,
        seed: int | None = None,
        clock: Callable[[], float] = time.monotonic,
        keep_commands: bool = False,
        walls: tuple[float, float, float, float] | None = None,
    ) -> None:
        """Create a robot `name` that will connect to `server_host:main_port` when run."""
        if not 10.0 <= odometry_hz <= 50.0:
            raise ValueError("odometry_hz must be within 10..50")
        self.name = name
        self.host = server_host
        self.main_port = main_port
        self.token = token
        self.model = model or DriveModel()
        self.pose = start_pose or Pose2D(0.0, 0.0, 0.0)
        self.pen_down = False
        # (x, y, pen down) of the true pose at every tick: the trace the pen leaves on the paper.
        self.trace: list[tuple[float, float, bool]] = []
        self.connected = asyncio.Event()
        self.connects = 0
        self.stops = 0
        self.errors: list[str] = []
        self.last_command: ReceivedCommand | None = None
        self.commands: list[ReceivedCommand] | None = [] if keep_commands else None
        self._period = 1.0 / odometry_hz
        self._walls = walls  # (x_min, y_min, x_max, y_max) the robot's centre cannot pass
        self._rng = random.Random(seed)
        self._clock = clock
        self._wheels = (0.0, 0.0)
        self._until = 0.0
        # (tick time, true pose, wheel speeds turning now): replaced as one, so a renderer in
        # another thread never sees a pose with the wrong time.
        self.pose_at: tuple[float, Pose2D, tuple[float, float]] = (clock(), self.pose, (0.0, 0.0))
        # The latest TICKS_KEPT of them, oldest first (replaced as one too): a frame rendered a
        # little after its capture time is drawn from the tick at or before it.
        self.ticks: tuple[tuple[float, Pose2D, tuple[float, float]], ...] = (self.pose_at,)
        self._writer: asyncio.StreamWriter | None = None
        self._task: asyncio.Task | None = None
        self._heartbeat_s = 0.5

    @property
    def wheels(self) -> tuple[float, float]:
        """The wheel speeds being applied now (zero once a command's ttl ran out)."""
        return self._wheels if self._clock() < self._until else (0.0, 0.0)

    def start(self) -> asyncio.Task:
        """Run the robot in a background task (connect, reconnect, move) until `close`."""
        if self._task is None:
            self._task = asyncio.create_task(self.run(), name=f"sim-robot-{self.name}")
        return self._task

    async def close(self) -> None:
        """Stop the robot and close its connection."""
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None

    def drop_connection(self) -> None:
        """Fault injection: abort the TCP connection as a WiFi drop would."""
        if self._writer is not None:
            self._writer.transport.abort()

    async def run(self) -> None:
        """Connect, serve the link, and on any failure reconnect with exponential backoff."""
        backoff = BACKOFF_FIRST_S
        while True:
            try:
                await self._session()
                backoff = BACKOFF_FIRST_S
            except (OSError, ConnectionError, TimeoutError, ValueError) as err:
                _LOGGER.debug("%s: link failed: %s", self.name, err)
            self.connected.clear()
            self._wheels, self._until = (0.0, 0.0), 0.0
            await asyncio.sleep(backoff * (0.5 + self._rng.random()))
            backoff = min(BACKOFF_MAX_S, backoff * 2)

    async def _session(self) -> None:
        """Run one connection: get a port, say hello, then obey messages while ticking odometry."""
        port, session = await self._ask_port()
        reader, writer = await asyncio.open_connection(self.host, port)
        self._writer = writer
        try:
            _send(writer, {"type": "hello", "robot": self.name, "session": session})
            welcome = await self._read(reader, 3.0)
            if welcome.get("type") != "welcome":
                raise ValueError(f"expected welcome, got {welcome}")
            self._heartbeat_s = float(welcome.get("heartbeat_s", 0.5))
            self.connects += 1
            self.connected.set()
            ticker = asyncio.create_task(self._tick(writer))
            try:
                while True:
                    message = await self._read(reader, max(1.0, 3 * self._heartbeat_s))
                    self._obey(message, writer)
            finally:
                ticker.cancel()
        finally:
            self._writer = None
            writer.close()

    async def _ask_port(self) -> tuple[int, str]:
        """Say hello on the main port and return the assigned (port, session)."""
        reader, writer = await asyncio.open_connection(self.host, self.main_port)
        try:
            hello = {"type": "hello", "robot": self.name, "protocol": 1}
            if self.token is not None:
                hello["token"] = self.token
            _send(writer, hello)
            answer = await self._read(reader, 3.0)
        finally:
            writer.close()
        if answer.get("type") != "assign":
            self.errors.append(str(answer.get("reason")))
            raise ValueError(f"refused: {answer.get('reason')}")
        return int(answer["port"]), str(answer["session"])

    async def _read(self, reader: asyncio.StreamReader, timeout_s: float) -> dict:
        """Read one JSON object line within timeout_s; errors if closed or not an object."""
        async with asyncio.timeout(timeout_s):
            line = await reader.readline()
        if not line:
            raise ConnectionError("server closed the connection")
        message = json.loads(line)
        if not isinstance(message, dict):
            raise ValueError("message is not an object")
        return message

    def _obey(self, message: dict, writer: asyncio.StreamWriter) -> None:
        """Act on one server message: drive, stop, pen, ping or error."""
        kind = message.get("type")
        now = self._clock()
        if kind == "drive":
            command = ReceivedCommand(
                int(message["seq"]),
                float(message["left"]),
                float(message["right"]),
                float(message["ttl_s"]),
                now,
            )
            self.last_command = command
            if self.commands is not None:
                self.commands.append(command)
            self._wheels, self._until = (command.left, command.right), now + command.ttl_s
        elif kind == "stop":
            self.stops += 1
            self._wheels, self._until = (0.0, 0.0), 0.0
        elif kind == "pen":
            self.pen_down = bool(message.get("down"))
        elif kind == "ping":
            pong = {"type": "pong"}
            if "id" in message:
                pong["id"] = message["id"]
            _send(writer, pong)
        elif kind == "error":
            self.errors.append(str(message.get("reason")))

    async def _tick(self, writer: asyncio.StreamWriter) -> None:
        """Integrate the physics and report odometry at the configured rate."""
        last = self._clock()
        next_at = last + self._rng.random() * self._period  # robots do not tick in lockstep
        while True:
            next_at += self._period
            await asyncio.sleep(max(0.0, next_at - self._clock()))
            now = self._clock()
            target_left, target_right = self.wheels
            _, _, (left, right) = self.pose_at
            self.pose = step(self.pose, left, right, now - last, self.model, self._rng)
            if self._walls is not None:
                self.pose = against_walls(self.pose, self._walls)
            left = ramp(left, target_left, now - last, self.model)
            right = ramp(right, target_right, now - last, self.model)
            # The speeds the wheels turn at from now on, stamped now: what the tracker takes an
            # odometry sample for (an EV3's tacho speed, the Pi's commanded speeds). The speeds
            # of the step just made would put every start, stop and reversal a tick late.
            reading = read_wheels(left, right, self.model, self._rng)
            self.pose_at = (now, self.pose, (left, right))
            self.ticks = (*self.ticks[1 - TICKS_KEPT :], self.pose_at)
            last = now
            if len(self.trace) < MAX_TRACE:
                self.trace.append((self.pose.x, self.pose.y, self.pen_down))
            _send(
                writer,
                {
                    "type": "odometry",
                    "t": now,
                    "omega_left": reading.omega_left,
                    "omega_right": reading.omega_right,
                },
            )


def against_walls(pose: Pose2D, walls: tuple[float, float, float, float]) -> Pose2D:
    """The pose held inside the walls: a robot driving into one stays there, wheels turning."""
    x_min, y_min, x_max, y_max = walls
    x, y = min(max(pose.x, x_min), x_max), min(max(pose.y, y_min), y_max)
    return pose if (x, y) == (pose.x, pose.y) else Pose2D(x, y, pose.yaw)


def _send(writer: asyncio.StreamWriter, message: dict) -> None:
    """Write one message as a compact JSON line."""
    writer.write(json.dumps(message, separators=(",", ":")).encode() + b"\n")
