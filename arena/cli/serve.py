"""`arena serve`: run the server for an arena.toml until SIGINT or SIGTERM."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import logging
import os
import signal
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import TYPE_CHECKING

from arena.config import ArenaConfig, ConfigError, OperatorConfig, port_clash

if TYPE_CHECKING:
    from aiohttp import web

    from arena.missions.files import MissionPlan

_LOGGER = logging.getLogger(__name__)
# Connections the kernel queues until accepted: a flood of connects (each cut at once by the
# per-address cap) must not fill the queue and make everyone else's SYN wait for a retry (1 s).
LISTEN_BACKLOG = 1024


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `serve` subcommand."""
    parser = subparsers.add_parser("serve", help="run the arena server")
    parser.add_argument("--config", required=True, help="path to arena.toml")
    parser.add_argument(
        "--host", default=None, help="listen address (default: config or 127.0.0.1)"
    )
    parser.add_argument(
        "--port", type=int, default=None, help="HTTP port (default: config or 8080)"
    )
    parser.add_argument(
        "--data-dir", default=None, help="data directory (default: config or .arena)"
    )
    parser.add_argument(
        "--mission", default=None, help="mission file to load (.csv, .json or .xlsx goal paths)"
    )
    # Once it has stopped, the process ends without the interpreter's teardown (see
    # arena.__main__.exit_at_once): SIGTERM to exit stays well under 2 s.
    parser.set_defaults(run=run, exit_at_once=True)


def apply_overrides(config: ArenaConfig, args: argparse.Namespace) -> ArenaConfig:
    """Command-line flags win over the config's [server] section."""
    server = config.server
    if args.host is not None:
        server = dataclasses.replace(server, host=args.host)
    if args.port is not None:
        if not 1 <= args.port <= 65535:
            raise ConfigError(f"--port: {args.port} is outside 1..65535")
        clash = port_clash(args.port, config.gateway)
        if clash:
            raise ConfigError(f"--port: {clash}")
        server = dataclasses.replace(server, port=args.port)
    if args.data_dir is not None:
        server = dataclasses.replace(server, data_dir=Path(args.data_dir).resolve())
    return dataclasses.replace(config, server=server)


def run(args: argparse.Namespace) -> int:
    """Load the config once, then serve until a signal arrives."""
    from arena.config import load_config
    from arena.store.lock import DataDirLock, DataDirLocked

    config = apply_overrides(load_config(args.config), args)
    mission = _load_mission(config, args.mission) if args.mission else None
    if args.log_level is None:
        logging.getLogger().setLevel(config.server.log_level)
    # The environment is read here, at the entry point, and passed down.
    database_url = config.database.url or os.environ.get("ARENA_DATABASE_URL") or None
    config = with_operator_password(config, os.environ.get("ARENA_OPERATOR_PASSWORD"))
    # One server per data directory, before anything in it is touched (its PostgreSQL above all).
    try:
        lock = DataDirLock.acquire(config.server.data_dir)
    except (DataDirLocked, OSError) as err:
        _LOGGER.error("cannot start: %s", err)
        return 1
    with lock:
        try:
            with asyncio.Runner(loop_factory=event_loop_factory()) as runner:
                runner.run(serve(config, database_url, mission))
        except StartupError as err:
            _LOGGER.error("cannot start: %s", err)
            return 1
    return 0


def event_loop_factory() -> Callable[[], asyncio.AbstractEventLoop] | None:
    """The event loop of uvloop where it is installed (asyncio's otherwise).

    Every connection costs the loop work before any of ours runs (accepting it, its transport,
    each read); asyncio does that in Python, with a task per accepted connection and a 256 kB
    buffer per read, uvloop in C with one read buffer. Under a flood of connections or requests
    that is what decides how long everyone else waits, and how much memory the flood leaves.
    """
    try:
        import uvloop
    except ImportError:
        return None
    return uvloop.new_event_loop


def with_operator_password(config: ArenaConfig, from_env: str | None) -> ArenaConfig:
    """The config with ARENA_OPERATOR_PASSWORD as the operator password, when it is set."""
    if not from_env:
        return config
    if len(from_env) < 8:
        raise ConfigError("ARENA_OPERATOR_PASSWORD: must be at least 8 characters long")
    return dataclasses.replace(config, operator=OperatorConfig(password=from_env))


class StartupError(RuntimeError):
    """A service could not start (database, camera, port); the message says which and why."""


def _load_mission(config: ArenaConfig, path: str) -> MissionPlan:
    """Read and check `--mission FILE` before anything starts (a bad file: exit 2, one line)."""
    from arena.missions.files import Area, MissionFileError, agent_references, read_mission_file

    area = Area(*config.missions.area_m) if config.missions.area_m else None
    agents = agent_references((r.name, r.agent_id) for r in config.robots)
    try:
        return read_mission_file(Path(path), agents, area)
    except MissionFileError as err:
        raise ConfigError(f"--mission: {err}") from None


async def serve(
    config: ArenaConfig, database_url: str | None, mission: MissionPlan | None = None
) -> None:
    """Start the app, wait for SIGINT/SIGTERM, then shut every service down in order."""
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    async with running_server(config, database_url, mission):
        await stop.wait()
        _LOGGER.info("shutting down")


@contextlib.asynccontextmanager
async def running_server(
    config: ArenaConfig, database_url: str | None, mission: MissionPlan | None = None
) -> AsyncIterator[web.Application]:
    """The app started and listening; every service shut down in order on leaving."""
    from arena.app import build_app
    from arena.config.tls import server_context
    from arena.http.runner import (
        GuardedRunner,
        ListeningSite,
        connection_budget,
        raise_open_file_limit,
    )

    app = build_app(config, database_url, mission)
    runner = GuardedRunner(
        app,
        per_address=config.server.max_connections_per_address,
        total=connection_budget(raise_open_file_limit()),
    )
    try:
        await runner.setup()
    except (OSError, RuntimeError, ValueError) as err:
        # Cluster, migration, calibration and source errors carry a message meant for the user.
        await runner.cleanup()
        raise StartupError(f"{type(err).__name__}: {err}") from err
    try:
        server = config.server
        tls = None
        if server.tls_cert is not None and server.tls_key is not None:
            tls = server_context(server.tls_cert, server.tls_key)  # checked at load already
        site = ListeningSite(
            runner, server.host, server.port, backlog=LISTEN_BACKLOG, ssl_context=tls
        )
        try:
            await site.start()
        except OSError as err:
            raise StartupError(
                f"cannot listen on {server.host}:{server.port}: {err.strerror}"
            ) from err
        _LOGGER.info("serving on %s://%s:%d", server.scheme, server.host, server.port)
        if not config.operator.password:
            _LOGGER.warning("no operator password set: the operator console is closed")
        yield app
    finally:
        await runner.cleanup()
        _LOGGER.info("stopped")
