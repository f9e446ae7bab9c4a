"""Benchmark: a drive message on `/game` to the simulated robot's socket, on loopback; prints JSON.

The whole server runs in this process (game loop ticking, a game running with zombies), one
simulated TCP robot (arena_robot_clients.sim) and one python-socketio player client too. The player
sends `drive` at 20 Hz, each with wheel speeds no other message has; the latency of one message
is from just before the client's emit to the robot's arrival stamp of the drive line that carries
those speeds (the same CLOCK_MONOTONIC). A baseline in the same run hands the same kind of commands
to the gateway directly (`gateway_to_robot_ms`). The overhead camera is left out: the robot's tracked pose
is published on the bus, as the tracker would.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import platform
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import aiohttp  # noqa: E402
import socketio  # noqa: E402
from aiohttp import web  # noqa: E402

from arena.app import build_app  # noqa: E402
from arena.app.keys import BUS, GAME, ROBOTS  # noqa: E402
from arena.bus import POSES  # noqa: E402
from arena.config import parse_config  # noqa: E402
from arena.model.types import Pose2D, PoseSource, RobotPose  # noqa: E402
from arena.sim.ports import free_port_block  # noqa: E402
from arena_robot_clients.sim.robot import SimRobot  # noqa: E402
from bench.robots import percentiles  # noqa: E402

UNREACHABLE_DB = "postgresql://bench@127.0.0.1:1/none"  # the store opens "down": no PostgreSQL


def _config(data_dir: Path):
    """One robot, a game on a 3 m x 2 m field, the gateway on free loopback ports."""
    base = free_port_block(3)
    return parse_config(
        {
            "server": {"data_dir": str(data_dir)},
            "robots": [
                {
                    "name": "r1",
                    "marker_id": 4,
                    "marker_size_m": 0.11,
                    "marker_height_m": 0.1,
                    "wheel_radius_m": 0.0275,
                    "wheel_distance_m": 0.114,
                }
            ],
            "gateway": {"host": "127.0.0.1", "main_port": base, "pool_ports": [base + 1, base + 2]},
            # Lives enough that the player stays in the game for the whole run.
            "game": {
                "bounds_m": {"x_min": 0.0, "y_min": 0.0, "x_max": 3.0, "y_max": 2.0},
                "lives": 99,
            },
        },
        Path("bench.toml"),
    )


async def _tracked(app: web.Application) -> None:
    """Publish the robot's pose at 30 Hz, as the tracker does for a robot the camera sees."""
    while True:
        pose = RobotPose("r1", 4, Pose2D(1.5, 1.0, 0.0), time.monotonic(), PoseSource.CAMERA)
        app[BUS].publish(POSES, pose)
        await asyncio.sleep(1 / 30)


async def run(messages: int, rate_hz: float, data_dir: Path) -> dict:
    """Serve, connect the robot and the player, send `messages` drives, measure each."""
    config = _config(data_dir)
    app = build_app(config, database_url=UNREACHABLE_DB)
    runner = web.AppRunner(app)
    await runner.setup()
    port = free_port_block(1)
    site = web.TCPSite(runner, "127.0.0.1", port)
    await site.start()
    url = f"http://127.0.0.1:{port}"
    robot = SimRobot("r1", "127.0.0.1", config.gateway.main_port, keep_commands=True)
    robot.start()
    pose_task = asyncio.create_task(_tracked(app))
    client = socketio.AsyncClient(reconnection=False)
    http = aiohttp.ClientSession(cookie_jar=aiohttp.CookieJar(unsafe=True))
    try:
        await asyncio.wait_for(robot.connected.wait(), 10)
        for _ in range(100):
            async with http.post(f"{url}/api/start", json={}) as response:
                if response.status == 200:
                    break
            await asyncio.sleep(0.05)
        cookie = "; ".join(f"{c.key}={c.value}" for c in http.cookie_jar)
        await client.connect(
            url, headers={"Cookie": cookie}, namespaces=["/game"], transports=["websocket"]
        )
        await client.call("ready", namespace="/game")
        loop = app[GAME]
        for _ in range(100):
            if loop.state.phase.value == "running":
                break
            await asyncio.sleep(0.05)
        sent: dict[float, float] = {}
        period = 1.0 / rate_hz
        next_at = time.monotonic()
        for i in range(messages):
            left = round(1.0 + i * 0.001, 3)
            sent[left] = time.monotonic()
            await client.emit("drive", {"left": left, "right": 1.0}, namespace="/game")
            next_at += period
            await asyncio.sleep(max(0.0, next_at - time.monotonic()))
        await asyncio.sleep(0.5)
        arrived = {c.left: c.received_at for c in robot.commands or () if c.left in sent}
        latencies = [arrived[left] - t for left, t in sent.items() if left in arrived]
        # Baseline in the same run: the same commands handed to the gateway directly (no browser,
        # no Socket.IO, no session checks), so a busy machine shows in both figures.
        gateway, direct = app[ROBOTS].gateway, {}
        next_at = time.monotonic()
        for i in range(messages):
            left = round(-1.0 - i * 0.001, 3)
            direct[left] = time.monotonic()
            gateway.drive("r1", left, 1.0)
            next_at += period
            await asyncio.sleep(max(0.0, next_at - time.monotonic()))
        await asyncio.sleep(0.5)
        arrived = {c.left: c.received_at for c in robot.commands or () if c.left in direct}
        baseline = [arrived[left] - t for left, t in direct.items() if left in arrived]
        ours, base = percentiles(latencies), percentiles(baseline)
        return {
            "input_to_robot_ms": ours,
            "gateway_to_robot_ms": base,
            "p99_ratio_to_gateway": (
                round(ours["p99"] / base["p99"], 2) if ours["p99"] and base["p99"] else None
            ),
            "messages": messages,
            "arrived": len(latencies),
            "rate_hz": rate_hz,
            "game_state": loop.state.phase.value,
            "game_ticks": loop.ticks,
            "game_late_ticks": loop.late_ticks,
            "python": platform.python_version(),
        }
    finally:
        pose_task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await pose_task
        if client.connected:
            await client.disconnect()
        await http.close()
        await robot.close()
        await runner.cleanup()


def main(argv: list[str] | None = None) -> int:
    """Parse arguments, run once, print the JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=600)
    parser.add_argument("--rate-hz", type=float, default=20.0)
    parser.add_argument("--data-dir", type=Path, default=Path(".bench-input"))
    args = parser.parse_args(argv)
    result = asyncio.run(run(args.messages, args.rate_hz, args.data_dir))
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
