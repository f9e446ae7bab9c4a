"""The arena of bench.spectators: the arena's own hub, fed by a synthetic pose source.

What spectators could cost an arena lives here: the bus, `/state`'s broadcaster and the one
emitter (`bus_context`), python-socketio's Redis manager (`ArenaRedisManager`) that publishes every
public push, and the refresh of the spectators' caches (`spectators_context`), as `arena serve`
composes them. Instead of cameras, `--robots` poses are published on the bus `--hz` times a
second, each stamped (`t`) with the monotonic clock just before it is handed to the bus; the
broadcaster sends them at once, so `t` is the emit time to within the loop's turn. Prints `ready`
when it serves; runs until stdin closes.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from aiohttp import web  # noqa: E402

from arena.app.bus import bus_context  # noqa: E402
from arena.app.keys import BUS, SIO, STATE  # noqa: E402
from arena.app.namespaces import namespaces_service  # noqa: E402
from arena.app.spectators import spectators_context  # noqa: E402
from arena.bus import POSES, Bus  # noqa: E402
from arena.hub.engine import ArenaSocketServer  # noqa: E402
from arena.hub.spectators import ArenaRedisManager  # noqa: E402
from arena.model.types import Pose2D, PoseSource, RobotPose  # noqa: E402


async def _publish(bus: Bus, robots: int, hz: float) -> None:
    loop = asyncio.get_running_loop()
    start = loop.time()
    n = 0
    while True:
        t = time.monotonic()
        for r in range(robots):
            pose = Pose2D(math.cos(t + r), math.sin(t + r), (t + r) % math.pi)
            bus.publish(POSES, RobotPose(f"r{r}", r, pose, t, PoseSource.FUSED, seen_t=t))
        n += 1
        await asyncio.sleep(max(0.0, start + n / hz - loop.time()))


async def main(args: argparse.Namespace) -> None:
    app = web.Application()
    app[BUS] = Bus()
    app[SIO] = ArenaSocketServer(client_manager=ArenaRedisManager(args.redis_url))
    app[SIO].attach(app)
    app.cleanup_ctx.extend([bus_context, namespaces_service(STATE).context, spectators_context])
    runner = web.AppRunner(app)
    await runner.setup()
    await web.TCPSite(runner, "127.0.0.1", args.port).start()
    task = asyncio.create_task(_publish(app[BUS], args.robots, args.hz))
    print("ready", flush=True)
    loop = asyncio.get_running_loop()
    await loop.run_in_executor(None, sys.stdin.read)  # until the bench closes stdin
    task.cancel()
    await runner.cleanup()


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--redis-url", required=True)
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--robots", type=int, default=10)
    parser.add_argument("--hz", type=float, default=30.0)
    asyncio.run(main(parser.parse_args()))
