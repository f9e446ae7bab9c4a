"""Shared helpers for the robot connectivity tests: free ports, configs, raw protocol clients."""

from __future__ import annotations

import asyncio
import contextlib
import json
import threading
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from arena.config import ArenaConfig, parse_config
from arena.model.types import OdometrySample
from arena.robots.gateway import RobotGateway
from arena.robots.state import LinkState
from tests.config_kit import loopback_gateway, merged


def robot_table(name: str, marker_id: int, **extra: Any) -> dict[str, Any]:
    """One `[[robots]]` table with the seed robot's geometry."""
    table = {
        "name": name,
        "marker_id": marker_id,
        "marker_size_m": 0.11,
        "marker_height_m": 0.1,
        "wheel_radius_m": 0.0275,
        "wheel_distance_m": 0.114,
    }
    table.update(extra)
    return table


def make_config(
    names: list[str],
    *,
    pool_size: int = 10,
    tokens: dict[str, str] | None = None,
    udp: dict[str, str] | None = None,
    gateway: dict[str, Any] | None = None,
    missions: dict[str, Any] | None = None,
    robot_extra: dict[str, dict[str, Any]] | None = None,
) -> ArenaConfig:
    """A validated config with `names` as robots and the gateway on free loopback ports."""
    robots = []
    for index, name in enumerate(names):
        extra: dict[str, Any] = {}
        if tokens and name in tokens:
            extra["token"] = tokens[name]
        if udp and name in udp:
            extra["udp_pose"] = udp[name]
        extra.update((robot_extra or {}).get(name, {}))
        robots.append(robot_table(name, 20 + index, **extra))
    gateway_table = loopback_gateway(
        pool_size + 1, handshake_timeout_s=0.5, heartbeat_s=0.1, link_timeout_s=0.5
    )
    data: dict[str, Any] = {"robots": robots, "gateway": merged(gateway_table, gateway)}
    if missions:
        data["missions"] = missions
    return parse_config(data, Path("test.toml"))


async def closed_within(reader: asyncio.StreamReader, timeout_s: float) -> bool:
    """Whether the peer closes the connection within `timeout_s` (reading what comes)."""
    try:
        async with asyncio.timeout(timeout_s):
            while await reader.read(65536):
                pass
    except TimeoutError:
        return False
    except ConnectionError:
        return True
    return True


class LineClient:
    """A raw newline-JSON TCP client for poking the gateway with good and bad input."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        """Wrap an open connection."""
        self.reader = reader
        self.writer = writer

    @classmethod
    async def connect(cls, port: int) -> LineClient:
        """Connect to 127.0.0.1:`port`."""
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        return cls(reader, writer)

    async def send(self, message: dict[str, Any] | bytes) -> None:
        """Send a message (dict as JSON line) or raw bytes."""
        data = message if isinstance(message, bytes) else json.dumps(message).encode() + b"\n"
        self.writer.write(data)
        await self.writer.drain()

    async def recv(self, timeout_s: float = 2.0) -> dict[str, Any] | None:
        """The next message, or None when the server closed the connection."""
        async with asyncio.timeout(timeout_s):
            line = await self.reader.readline()
        return json.loads(line) if line else None

    async def recv_type(self, kind: str, timeout_s: float = 2.0) -> dict[str, Any]:
        """Skip messages until one of type `kind` arrives."""
        async with asyncio.timeout(timeout_s):
            while True:
                message = await self.recv(timeout_s)
                assert message is not None, f"closed while waiting for {kind}"
                if message["type"] == kind:
                    return message

    async def closed(self, timeout_s: float = 2.0) -> bool:
        """Whether the server closes the connection within `timeout_s` (reading what is left)."""
        return await closed_within(self.reader, timeout_s)

    def close(self) -> None:
        """Close our side."""
        self.writer.close()


async def join(config: ArenaConfig, name: str, token: str | None = None) -> LineClient:
    """Run the whole handshake for `name` and return the welcomed pool-port connection."""
    main = await LineClient.connect(config.gateway.main_port)
    hello: dict[str, Any] = {"type": "hello", "robot": name, "protocol": 1}
    if token is not None:
        hello["token"] = token
    await main.send(hello)
    assign = await main.recv()
    main.close()
    assert assign is not None and assign["type"] == "assign", assign
    link = await LineClient.connect(assign["port"])
    await link.send({"type": "hello", "robot": name, "session": assign["session"]})
    welcome = await link.recv()
    assert welcome is not None and welcome["type"] == "welcome", welcome
    return link


class ClientThread:
    """A blocking robot client (`run()`, `shutdown()`) in a daemon thread for a `with` block."""

    def __init__(self, client: Any) -> None:
        self.client = client
        self.thread = threading.Thread(target=client.run, daemon=True)

    def __enter__(self) -> ClientThread:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.client.shutdown()
        self.thread.join(timeout=3.0)
        assert not self.thread.is_alive()


@dataclass(frozen=True)
class RunningGateway:
    """A started gateway, the config it runs on, and every sample and link state it published."""

    config: ArenaConfig
    gateway: RobotGateway
    odometry: list[OdometrySample] = field(default_factory=list)
    states: list[LinkState] = field(default_factory=list)


@contextlib.asynccontextmanager
async def running_gateway(config: ArenaConfig) -> AsyncIterator[RunningGateway]:
    odometry: list[OdometrySample] = []
    states: list[LinkState] = []
    gateway = RobotGateway(config, odometry.append, states.append)
    await gateway.start()
    try:
        yield RunningGateway(config, gateway, odometry, states)
    finally:
        await gateway.stop()
