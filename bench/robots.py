"""Benchmark: 10 simulated robots, 20 Hz commands and 20 Hz odometry on loopback; prints JSON.

The gateway runs in this process; the robots run in a child process (`python -m
arena_robot_clients.sim`) so their CPU is not counted. Both sides stamp with CLOCK_MONOTONIC, which
is one clock for every process of the machine, so one-way latencies are measured directly.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from arena.config import parse_config  # noqa: E402
from arena.robots.gateway import RobotGateway  # noqa: E402
from arena.sim.ports import free_port_block  # noqa: E402


def percentiles(values: list[float]) -> dict[str, float | None]:
    """p50/p99/max in milliseconds."""
    if not values:
        return {"p50": None, "p99": None, "max": None}
    ordered = sorted(values)
    q = statistics.quantiles(ordered, n=100, method="inclusive") if len(ordered) > 1 else ordered
    return {
        "p50": round(statistics.median(ordered) * 1000, 3),
        "p99": round((q[98] if len(ordered) > 1 else ordered[0]) * 1000, 3),
        "max": round(ordered[-1] * 1000, 3),
    }


async def bench(robots: int, hz: float, duration_s: float) -> dict:
    """Run the fleet against the gateway and measure."""
    names = [f"bench{i}" for i in range(robots)]
    base = free_port_block(robots + 1)
    config = parse_config(
        {
            "robots": [
                {
                    "name": n,
                    "marker_id": 20 + i,
                    "marker_size_m": 0.1,
                    "wheel_radius_m": 0.03,
                    "wheel_distance_m": 0.12,
                }
                for i, n in enumerate(names)
            ],
            "gateway": {
                "host": "127.0.0.1",
                "main_port": base,
                "pool_ports": [base + 1, base + robots],
            },
        },
        Path("bench.toml"),
    )
    measuring = False
    odometry_latency: list[float] = []
    gateway: RobotGateway

    def on_odometry(sample) -> None:
        now = time.monotonic()
        if measuring:
            offset = gateway.link_state(sample.robot).clock_offset_s or 0.0
            odometry_latency.append(now - (sample.t - offset))  # back to the robot's send time

    gateway = RobotGateway(config, on_odometry, lambda state: None)
    await gateway.start()
    child = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "arena_robot_clients.sim", "--port", str(base), "--names",
        ",".join(names), "--odometry-hz", str(hz), "--duration", str(duration_s + 6.0),
        "--report", cwd=REPO, stdout=subprocess.PIPE,
    )  # fmt: skip
    async with asyncio.timeout(10.0):
        while not all(gateway.link_state(n).connected for n in names):  # noqa: ASYNC110
            await asyncio.sleep(0.05)
    sent: dict[tuple[str, int], float] = {}
    period = 1.0 / hz
    loop = asyncio.get_running_loop()

    async def drive_for(seconds: float, record: bool) -> None:
        end = loop.time() + seconds
        next_at = loop.time()
        tick = 0
        while loop.time() < end:
            tick += 1
            for name in names:
                seq = gateway.drive(name, 1.0 + 0.001 * tick, 1.0, ttl_s=0.3)
                if record and seq is not None:
                    sent[(name, seq)] = time.monotonic()
            next_at += period
            await asyncio.sleep(max(0.0, next_at - loop.time()))

    await drive_for(1.0, record=False)  # warm-up
    measuring = True
    cpu0, wall0 = time.process_time(), time.monotonic()
    await drive_for(duration_s, record=True)
    cpu1, wall1 = time.process_time(), time.monotonic()
    measuring = False
    stdout, _ = await child.communicate()
    links = gateway.links
    await gateway.stop()
    report = json.loads(stdout.decode().strip().splitlines()[-1])
    command_latency = [
        received - sent[(name, seq)]
        for name, commands in report.items()
        for seq, received in commands
        if (name, seq) in sent
    ]
    return {
        "benchmark": "robots",
        "robots": robots,
        "command_hz": hz,
        "odometry_hz": hz,
        "duration_s": round(wall1 - wall0, 3),
        "commands_sent": len(sent),
        "commands_received": len(command_latency),
        "command_to_robot_ms": percentiles(command_latency),
        "odometry_samples": len(odometry_latency),
        "odometry_to_bus_ms": percentiles(odometry_latency),
        "server_cpu_percent_of_one_core": round(100.0 * (cpu1 - cpu0) / (wall1 - wall0), 2),
        "link_errors": sum(s.errors for s in links.values()),
        "targets": {"command_p99_ms": 5.0, "odometry_p99_ms": 5.0, "server_cpu_percent": 10.0},
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
    }


def main() -> int:
    """Parse arguments, run, print one JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=10)
    parser.add_argument("--hz", type=float, default=20.0)
    parser.add_argument("--duration", type=float, default=10.0)
    args = parser.parse_args()
    result = asyncio.run(bench(args.robots, args.hz, args.duration))
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
