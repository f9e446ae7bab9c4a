"""The real app served as `arena serve` serves it (GuardedRunner: caps, deadlines), on loopback."""

from __future__ import annotations

import contextlib
import socket
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aiohttp import web

from arena.app import build_app
from arena.config import ArenaConfig, parse_config
from arena.http.runner import LINGER_S, PENDING_CAP, GuardedRunner, connection_budget
from arena.missions.files import MissionPlan
from tests.config_kit import loopback_gateway, merged
from tests.operator_kit import PASSWORD
from tests.robots_kit import robot_table


@dataclass(frozen=True)
class Served:
    """A running server and how to reach it."""

    app: web.Application
    runner: GuardedRunner
    config: ArenaConfig
    port: int

    @property
    def url(self) -> str:
        """The server's base URL."""
        return f"http://127.0.0.1:{self.port}"


def served_config(tmp_path: Path, password: str | None = PASSWORD, **sections: Any) -> ArenaConfig:
    """Two robots, the gateway on free loopback ports, the operator `password` (None: unset);
    `sections` replace or extend the tables."""
    kit: dict[str, Any] = {
        "robots": [robot_table("r1", 20), robot_table("r2", 21)],
        "gateway": loopback_gateway(3),
        "server": {"data_dir": str(tmp_path / "data")},
    }
    if password is not None:
        kit["operator"] = {"password": password}
    return parse_config(merged(kit, sections), tmp_path / "arena.toml")


@contextlib.asynccontextmanager
async def serving(
    config: ArenaConfig,
    database_url: str,
    *,
    pending: int = PENDING_CAP,
    linger_s: float = LINGER_S,
    mission: MissionPlan | None = None,
) -> AsyncIterator[Served]:
    """Serve `config`'s app on a free loopback port until the block ends (at most `pending`
    connections without a request, unread bodies read on `linger_s` at most), with `mission`
    loaded as `arena serve --mission` loads it."""
    app = build_app(config, database_url, mission)
    runner = GuardedRunner(
        app,
        per_address=config.server.max_connections_per_address,
        total=connection_budget(4096),
        pending=pending,
        linger_s=linger_s,
    )
    await runner.setup()
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    try:
        site = web.SockSite(runner, sock)
        await site.start()
        yield Served(app, runner, config, sock.getsockname()[1])
    finally:
        await runner.cleanup()
        sock.close()
