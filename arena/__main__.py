"""The `arena` command line: parse arguments, load config once, hand off to a subcommand."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import logging
import os
import sys

# Before numpy and OpenCV load their OpenBLAS (each its own copy): arena's linear algebra is on
# small matrices (5x5 filters, 3x3 solves, PnP), which OpenBLAS runs in the calling thread anyway,
# and the pools' threads only spun: 0.2 s more CPU in every start of `arena track` (2 cores).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from arena import __version__
from arena.cli.extras import MissingExtra
from arena.cli.logfilter import rate_limited_handler
from arena.config import ConfigError

# Each module registers one subcommand; its heavy imports stay inside its run function.
COMMAND_MODULES = (
    "arena.cli.serve",
    "arena.cli.calibrate",
    "arena.cli.track",
    "arena.cli.demo",
    "arena.cli.init",
    "arena.cli.replay",
    "arena.cli.spectate",
)


class _Parser(argparse.ArgumentParser):
    """argparse that exits 2 with one clear line on bad arguments."""

    def error(self, message: str) -> None:  # type: ignore[override]
        """Print `prog: error: message` and exit 2, without the usage block."""
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The parser with every registered subcommand."""
    parser = _Parser(prog="arena", description="Camera-tracked robot arena server and tools.")
    parser.add_argument("--version", action="version", version=f"arena {__version__}")
    parser.add_argument("--log-level", choices=("DEBUG", "INFO", "WARNING", "ERROR"), default=None)
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the process exit code. As the program (no `argv`: the command line),
    a command that asks for it ends the process at once instead of returning; called with
    `argv` (a test, a benchmark) it returns."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "run", None):
        parser.print_help()
        return 2
    # Repeats are rate-limited, so no input (bad packets, no free file descriptors) fills the disk.
    logging.basicConfig(level=args.log_level or "INFO", handlers=[rate_limited_handler()])
    try:
        code = int(args.run(args) or 0)
    except (ConfigError, MissingExtra) as err:
        print(f"arena: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    if argv is None and getattr(args, "exit_at_once", False):
        exit_at_once(code)
    return code


def exit_at_once(code: int) -> None:
    """End the process now, its logs flushed, without the interpreter's teardown.

    For a command that has closed everything it opened (`arena serve`: its services stopped, its
    database stopped, its lock released): tearing down the modules it imported (numpy, OpenCV,
    numba, asyncpg...) takes a second or more and only delays the exit a supervisor waits for.
    """
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    os._exit(code)


if __name__ == "__main__":
    sys.exit(main())
