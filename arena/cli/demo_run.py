"""The demo's parts composed, in start order: cameras and config, the real server, the robots.

Each part is an async context, so leaving stops them in reverse order (robots, server with its
PostgreSQL, cameras) whether the demo ends by a signal, its duration or an error.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from dataclasses import dataclass

import cv2
from aiohttp import web

from arena.cli.serve import running_server
from arena.sim.demo.bots import BotTeam, bots_playing
from arena.sim.demo.live import Demo, DemoOptions, robots_running, running_sim


@dataclass
class RunningDemo:
    """The simulated arena and the server app it talks to."""

    sim: Demo
    app: web.Application
    bots: BotTeam | None


@contextlib.asynccontextmanager
async def running_demo(options: DemoOptions) -> AsyncIterator[RunningDemo]:
    """Every part of the demo running until leaving.

    Everything shares one process on a small machine: the cameras render, decode and detect in
    threads of their own, so OpenCV's thread pool would only add contention (one thread each).
    """
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        async with (
            running_sim(options) as sim,
            running_server(sim.config, options.database_url) as app,
            robots_running(sim.robots),
        ):
            team = BotTeam(sim.base_url, options.bots, wait_for_person=not options.headless)
            async with bots_playing(team if options.bots else None):
                yield RunningDemo(sim, app, team if options.bots else None)
    finally:
        cv2.setNumThreads(threads)


async def wait_for_stop(stop: asyncio.Event, duration_s: float | None) -> None:
    """Until `stop` is set or `duration_s` has passed."""
    if duration_s is None:
        await stop.wait()
        return
    with contextlib.suppress(TimeoutError):
        async with asyncio.timeout(duration_s):
            await stop.wait()
