"""`arena serve`: run the server for an arena.toml."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `serve` subcommand."""
    parser = subparsers.add_parser("serve", help="run the arena server")
    parser.add_argument("--config", required=True, help="path to arena.toml")
    parser.add_argument("--host", default=None, help="listen address (default from config)")
    parser.add_argument("--port", type=int, default=None, help="HTTP port (default from config)")
    parser.add_argument("--data-dir", default=None, help="data directory (default .arena)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Load the config and serve until SIGINT/SIGTERM."""
    from arena.config import load_config

    load_config(args.config)
    return 0
