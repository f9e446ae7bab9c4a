"""`arena demo`: the simulated arena, the real server and its pages, on this machine."""

from __future__ import annotations

import argparse
import asyncio
import logging
import os
import signal
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from arena.config import ConfigError

if TYPE_CHECKING:
    from arena.sim.demo.live import DemoOptions

_LOGGER = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `demo` subcommand."""
    parser = subparsers.add_parser("demo", help="run a simulated arena with the real server")
    parser.add_argument("--robots", type=int, default=2, help="simulated robots, 1..10 (2)")
    parser.add_argument(
        "--cameras",
        type=int,
        default=1,
        help="overhead cameras: 1, or 2 side by side over a wider arena (1)",
    )
    parser.add_argument("--bots", type=int, default=0, help="robots played by bot players (0)")
    parser.add_argument(
        "--headless", action="store_true", help="no person: a bot game starts by itself"
    )
    parser.add_argument("--duration", type=float, default=None, help="seconds, default forever")
    # As for `arena serve`: the flag, else its ARENA_* variable, else the default.
    parser.add_argument("--port", default=None, help="HTTP port ($ARENA_SERVER_PORT, 8080)")
    parser.add_argument("--data-dir", default=None, help="data directory ($ARENA_DATA_DIR, .arena)")
    parser.set_defaults(run=run)


def options_from(args: argparse.Namespace, environ: Mapping[str, str]) -> DemoOptions:
    """Checked options; ConfigError (exit 2) names the bad one."""
    from arena.config import without_file
    from arena.sim.demo.arena import MAX_CAMERAS, MAX_ROBOTS
    from arena.sim.demo.live import DemoOptions

    if not 1 <= args.robots <= MAX_ROBOTS:
        raise ConfigError(f"--robots: {args.robots} is outside 1..{MAX_ROBOTS}")
    if not 1 <= args.cameras <= MAX_CAMERAS:
        raise ConfigError(f"--cameras: {args.cameras} is outside 1..{MAX_CAMERAS}")
    if not 0 <= args.bots <= args.robots:
        raise ConfigError(f"--bots: {args.bots} is outside 0..{args.robots} (the robots)")
    if args.headless and not args.bots:
        raise ConfigError("--headless: nobody would play; give --bots N")
    if args.duration is not None and not args.duration > 0:
        raise ConfigError(f"--duration: {args.duration} must be a positive number of seconds")
    port = without_file("server.port", ("--port", args.port), environ)
    data_dir = without_file("server.data_dir", ("--data-dir", args.data_dir), environ)
    assert isinstance(port, int) and isinstance(data_dir, Path)
    return DemoOptions(
        robots=args.robots,
        cameras=args.cameras,
        bots=args.bots,
        headless=args.headless,
        duration_s=args.duration,
        port=port,
        data_dir=data_dir.resolve(),
    )


def run(args: argparse.Namespace) -> int:
    """Lock the data directory, run the demo until a signal or the duration's end."""
    from arena.cli.serve import StartupError, event_loop_factory
    from arena.store.lock import DataDirLock, DataDirLocked

    options = options_from(args, os.environ)
    try:
        lock = DataDirLock.acquire(options.data_dir)
    except (DataDirLocked, OSError) as err:
        _LOGGER.error("cannot start: %s", err)
        return 1
    with lock:
        try:
            # On uvloop where it is installed, as `arena serve` runs (event_loop_factory's why).
            with asyncio.Runner(loop_factory=event_loop_factory()) as runner:
                runner.run(_demo(options))
        except StartupError as err:
            _LOGGER.error("cannot start: %s", err)
            return 1
    return 0


async def _demo(options: DemoOptions) -> None:
    """Run every part, print where to go, wait, stop."""
    from arena.cli.demo_run import running_demo, wait_for_stop

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    t0 = time.monotonic()
    async with running_demo(options) as demo:
        sim = demo.sim
        print(f"arena demo: {len(sim.robots)} robots, ready in {time.monotonic() - t0:.1f} s")
        for what, url in sim.urls().items():
            print(f"  {what + ':':19} {url}")
        # Printed once, here, and never logged.
        print(f"  {'operator password:':19} {sim.password}")
        if options.bots:
            when = "playing now" if options.headless else "join when a person presses Start"
            print(f"  {'bot players:':19} {options.bots} ({when})")
        print("Ctrl+C stops everything.", flush=True)
        await wait_for_stop(stop, options.duration_s)
        _LOGGER.info("demo: stopping")
