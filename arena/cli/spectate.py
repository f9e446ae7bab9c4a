"""`arena spectate`: serve the pages and the read-only namespaces to spectators, from Redis."""

from __future__ import annotations

import argparse
import asyncio
import logging
import os
import signal

from arena.config import ConfigError

_LOGGER = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `spectate` subcommand."""
    parser = subparsers.add_parser(
        "spectate", help="serve spectators (pages, /state, /kiosk) from the arena's Redis"
    )
    parser.add_argument(
        "--config", default=None, help="the arena's arena.toml, with [hub] redis_url"
    )
    parser.add_argument("--host", default=None, help="listen address (default: as arena serve)")
    parser.add_argument("--port", default=None, help="HTTP port (default: as arena serve)")
    parser.add_argument("--data-dir", default=None, help="accepted for symmetry; nothing is kept")
    parser.set_defaults(run=run, exit_at_once=True)


def run(args: argparse.Namespace) -> int:
    """Load the config once, then serve spectators until SIGINT or SIGTERM."""
    from arena.cli.serve import event_loop_factory, server_flags
    from arena.config import load_layered

    config = load_layered(args.config, server_flags(args), os.environ)
    if not config.hub.redis_url:
        raise ConfigError(f"{config.path.name}: hub.redis_url: is required by arena spectate")
    with asyncio.Runner(loop_factory=event_loop_factory()) as runner:
        return runner.run(_serve(config))


async def _serve(config: object) -> int:
    from aiohttp import web

    from arena.app.spectate import build_spectate_app
    from arena.config import ArenaConfig

    assert isinstance(config, ArenaConfig)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    runner = web.AppRunner(build_spectate_app(config))
    await runner.setup()
    try:
        host, port = config.server.host, config.server.port
        try:
            await web.TCPSite(runner, host, port).start()
        except OSError as err:
            _LOGGER.error("cannot listen on %s:%d: %s", host, port, err.strerror)
            return 1
        _LOGGER.info("serving spectators on http://%s:%d", host, port)
        await stop.wait()
    finally:
        await runner.cleanup()
    return 0
