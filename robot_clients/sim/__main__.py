"""`python -m arena_robot_clients.sim`: run simulated robots against an arena server."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import sys

from .fleet import make_fleet, run_fleet
from .physics import DriveModel


def build_parser() -> argparse.ArgumentParser:
    """The command line of the simulated fleet."""
    parser = argparse.ArgumentParser(
        prog="python -m arena_robot_clients.sim", description="Run simulated robots."
    )
    parser.add_argument("--host", default="127.0.0.1", help="server address")
    parser.add_argument(
        "--port", type=int, default=None, help="gateway main port (the config's, else 18080)"
    )
    parser.add_argument("--config", help="arena.toml: take robot names and geometry from it")
    parser.add_argument("--names", help="comma-separated robot names (default sim1..simN)")
    parser.add_argument("--robots", type=int, default=10, help="how many, without --names")
    parser.add_argument("--odometry-hz", type=float, default=20.0)
    parser.add_argument("--duration", type=float, default=None, help="seconds, default forever")
    parser.add_argument(
        "--report", action="store_true", help="print each robot's received commands as JSON"
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the fleet; exit 2 on bad arguments or config."""
    args = build_parser().parse_args(argv)
    models = None
    tokens = None
    port = args.port if args.port is not None else 18080
    if args.config:
        from arena.config import ConfigError, load_config

        try:
            config = load_config(args.config)
        except ConfigError as err:
            print(f"sim: {err}", file=sys.stderr)
            return 2
        names = [r.name for r in config.robots]
        if args.port is None:
            port = config.gateway.main_port
        tokens = [r.token for r in config.robots]
        models = [
            DriveModel(
                wheel_radius_m=r.wheel_radius_m,
                wheel_distance_m=r.wheel_distance_m,
                max_wheel_speed_rad_s=r.max_wheel_speed_rad_s,
            )
            for r in config.robots
        ]
    elif args.names:
        names = [n for n in args.names.split(",") if n]
    else:
        names = [f"sim{i + 1}" for i in range(args.robots)]
    if not names:
        print("sim: no robots to run", file=sys.stderr)
        return 2
    robots = make_fleet(
        names,
        args.host,
        port,
        models=models,
        tokens=tokens,
        odometry_hz=args.odometry_hz,
        keep_commands=args.report,
    )
    with contextlib.suppress(KeyboardInterrupt):
        asyncio.run(run_fleet(robots, args.duration))
    if args.report:
        report = {r.name: [[c.seq, c.received_at] for c in (r.commands or [])] for r in robots}
        json.dump(report, sys.stdout)
        sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
