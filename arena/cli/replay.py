"""`arena replay FILE.mcap`: serve a recording to the pages and `/state` as if it were live."""

from __future__ import annotations

import argparse
import asyncio
import logging
import signal
from pathlib import Path
from typing import TYPE_CHECKING

from arena.config import ConfigError

if TYPE_CHECKING:
    from arena.recording.reader import RecordingInfo

_LOGGER = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `replay` subcommand."""
    parser = subparsers.add_parser("replay", help="serve a recording (.mcap) as if it were live")
    parser.add_argument("file", help="an MCAP recording of arena serve ([recording] dir)")
    parser.add_argument("--host", default="127.0.0.1", help="listen address (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8080, help="HTTP port (default 8080)")
    parser.add_argument("--speed", type=float, default=1.0, help="0.25, 0.5, 1, 2 or 4")
    parser.add_argument("--paused", action="store_true", help="start paused")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Read the recording's summary, then serve it until SIGINT or SIGTERM."""
    from arena.cli.serve import event_loop_factory
    from arena.recording.playback import SPEEDS
    from arena.recording.reader import RecordingError, recording_info

    if args.speed not in SPEEDS:
        raise ConfigError(f"--speed: {args.speed:g} is not one of {', '.join(map(str, SPEEDS))}")
    if not 1 <= args.port <= 65535:
        raise ConfigError(f"--port: {args.port} is outside 1..65535")
    path = Path(args.file)
    try:
        info = recording_info(path)
    except RecordingError as err:
        raise ConfigError(str(err)) from None
    if info.topics.get("/poses", 0) == 0:
        raise ConfigError(f"{path}: no poses recorded")
    with asyncio.Runner(loop_factory=event_loop_factory()) as runner:
        return runner.run(_serve(path, info, args))


async def _serve(path: Path, info: RecordingInfo, args: argparse.Namespace) -> int:
    from aiohttp import web

    from arena.app.replay import build_replay_app

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    runner = web.AppRunner(build_replay_app(path, info, args.speed, args.paused))
    await runner.setup()
    try:
        site = web.TCPSite(runner, args.host, args.port)
        try:
            await site.start()
        except OSError as err:
            _LOGGER.error("cannot listen on %s:%d: %s", args.host, args.port, err.strerror)
            return 1
        seconds = (info.end_ns - info.start_ns) / 1e9
        complete = "" if info.complete else " (cut short: read up to its last chunk)"
        _LOGGER.info(
            "replaying %s: %d poses over %.1f s%s", path.name, info.topics["/poses"], seconds,
            complete,
        )  # fmt: skip
        print(f"Replay: http://{args.host}:{args.port}/replay", flush=True)
        await stop.wait()
    finally:
        await runner.cleanup()
    return 0
