"""`arena serve`: run the server for an arena.toml until SIGINT or SIGTERM."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import os
import signal
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import TYPE_CHECKING

from arena.config import ArenaConfig, ConfigError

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
    parser.add_argument(
        "--config", default=None, help="path to arena.toml (default: $ARENA_CONFIG or ./arena.toml)"
    )
    # Each flag wins over its ARENA_* variable, which wins over the file (arena.config.layers).
    parser.add_argument(
        "--host",
        default=None,
        help="listen address (default: $ARENA_SERVER_HOST, config, 127.0.0.1)",
    )
    parser.add_argument(
        "--port", default=None, help="HTTP port (default: $ARENA_SERVER_PORT, config, 8080)"
    )
    parser.add_argument(
        "--data-dir", default=None, help="data directory (default: $ARENA_DATA_DIR, config, .arena)"
    )
    parser.add_argument(
        "--mission", default=None, help="mission file to load (.csv, .json or .xlsx goal paths)"
    )
    # Once it has stopped, the process ends without the interpreter's teardown (see
    # arena.__main__.exit_at_once): SIGTERM to exit stays well under 2 s.
    parser.set_defaults(run=run, exit_at_once=True)


def server_flags(args: argparse.Namespace) -> dict[str, tuple[str, str | None]]:
    """The [server] keys the command line sets, by dotted key."""
    return {
        "server.host": ("--host", args.host),
        "server.port": ("--port", args.port),
        "server.data_dir": ("--data-dir", args.data_dir),
    }


def run(args: argparse.Namespace) -> int:
    """Load the config once, then serve until a signal arrives."""
    from arena.config import load_layered
    from arena.store.lock import DataDirLock, DataDirLocked

    # The environment is read here, at the entry point, and passed down in the config.
    config = load_layered(args.config, server_flags(args), os.environ)
    mission = _load_mission(config, args.mission) if args.mission else None
    if args.log_level is None:
        logging.getLogger().setLevel(config.server.log_level)
    database_url = config.database.url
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


class StartupError(RuntimeError):
    """A service could not start (database, camera, port); the message says which and why."""


def _load_mission(config: ArenaConfig, path: str) -> MissionPlan:
    """Read and check `--mission FILE` before anything starts (a bad file: exit 2, one line)."""
    from arena.missions.files import (
        Area,
        MissionFileError,
        agent_references,
        file_limits,
        read_mission_file,
    )

    area = Area(*config.missions.area_m) if config.missions.area_m else None
    agents = agent_references((r.name, r.agent_id) for r in config.robots)
    try:
        return read_mission_file(Path(path), agents, area, file_limits(config.missions))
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
