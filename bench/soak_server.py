"""The soak's server process (bench/soak.py starts it): `arena demo --headless` plus faults on stdin.

It runs what `arena demo --headless --bots N --robots M` runs (the live cameras, the real server on
the given PostgreSQL, the simulated TCP robots, the bot players) and prints one JSON line when it
is ready: `{"ready": true, "base_url", "password", "robots", "pid"}`. Then each line on stdin is one
fault, answered by one JSON line on stdout when it is over:

- `{"fault": "robot_link", "robot": "robot3", "seconds": 5}`: the robot's TCP link is aborted (as a
  WiFi drop would) and the robot stays away for `seconds`, then reconnects by itself.
- `{"fault": "overhead", "seconds": 3}`: the overhead camera stops serving (its stream and port
  closed) for `seconds`, then serves again on the same port.

The end of stdin or SIGTERM stops every part, after one last line: the ids of every game the
server started and ended, `{"games": {"game_started": [...], "game_over": [...]}}`. The log goes
to stderr in the server's format.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import logging
import os
import signal
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from aiohttp import web

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from arena.app.keys import BUS  # noqa: E402
from arena.bus import CAMERA_POSES, CAMERA_STATS, GAME, GameFrame  # noqa: E402
from arena.cli.demo_run import running_demo  # noqa: E402
from arena.cli.logfilter import rate_limited_handler  # noqa: E402
from arena.sim.demo.live import Demo, DemoOptions  # noqa: E402

_LOGGER = logging.getLogger("bench.soak_server")
MAX_SECONDS = 120.0  # the longest fault a line may ask for
KEPT_EVENTS = frozenset({"player_frozen", "player_resumed", "player_out"})


def _watch_game(
    app: web.Application, seen: list[tuple[float, Mapping[str, Any]]]
) -> Callable[[], None]:
    """Keep the game's events as the server makes them (arrival time, event); unsubscribe."""

    def on_frame(frame: GameFrame) -> None:
        now = time.monotonic()
        seen.extend((now, e) for e in frame.events if e["type"] in KEPT_EVENTS)

    return app[BUS].subscribe(GAME, on_frame)


def _first(seen: list[tuple[float, Any]], t: float, match: Callable[[Any], bool]) -> float | None:
    """Seconds from `t` to the first of `seen` that matches."""
    return next((round(at - t, 3) for at, value in seen if at >= t and match(value)), None)


async def cut_robot_link(
    sim: Demo, app: web.Application, name: str, seconds: float
) -> dict[str, Any]:
    """Abort robot `name`'s link, keep it away `seconds`, let it reconnect; what the game did."""
    robot = next((r for r in sim.robots if r.name == name), None)
    if robot is None:
        return {"error": f"no robot {name!r}"}
    frame = app[BUS].latest(GAME).get(None)
    players = frame.snapshot["players"] if frame is not None else []
    player = next((p["id"] for p in players if p["robot"] == name), None)
    seen: list[tuple[float, Mapping[str, Any]]] = []
    unsubscribe = _watch_game(app, seen)
    try:
        connects, t = robot.connects, time.monotonic()
        robot.drop_connection()
        await robot.close()
        robot.connected.clear()
        await asyncio.sleep(seconds)
        back = time.monotonic()
        robot.start()
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(30):
                await robot.connected.wait()
        reconnected = time.monotonic()
        with contextlib.suppress(TimeoutError):  # the player resumes a moment later
            async with asyncio.timeout(10):
                while _first(seen, t, lambda e: e["type"] == "player_resumed") is None:  # noqa: ASYNC110
                    await asyncio.sleep(0.05)
    finally:
        unsubscribe()
    mine = [(at, e) for at, e in seen if e.get("player") == player]
    return {
        "robot": name,
        "player": player,
        "reconnected": robot.connects == connects + 1,
        "reconnect_s": round(reconnected - back, 3),
        "frozen_after_s": _first(mine, t, lambda e: e["type"] == "player_frozen"),
        "frozen_reason": next((e["reason"] for _, e in mine if e["type"] == "player_frozen"), None),
        "resumed_after_s": _first(mine, t, lambda e: e["type"] == "player_resumed"),
        "player_out": any(e["type"] == "player_out" for _, e in mine),
    }


async def cut_overhead(sim: Demo, app: web.Application, seconds: float) -> dict[str, Any]:
    """Stop serving the overhead camera for `seconds`, then serve it again on its port; what the
    server's pipeline reported (status changes, when located poses came back)."""
    statuses: list[tuple[float, str]] = []
    poses: list[tuple[float, str]] = []
    bus = app[BUS]
    unsubscribe = [
        bus.subscribe(CAMERA_STATS, lambda s: statuses.append((time.monotonic(), s.status.value))),
        bus.subscribe(CAMERA_POSES, lambda p: poses.append((time.monotonic(), p.robot))),
    ]
    try:
        port, t = sim.overhead.port, time.monotonic()
        await sim.overhead.stop()
        await asyncio.sleep(seconds)
        await sim.overhead.start(port)
        back = time.monotonic()
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(30):
                while _first(poses, back, bool) is None or not statuses or statuses[-1][1] != "ok":  # noqa: ASYNC110
                    await asyncio.sleep(0.05)
    finally:
        for stop in unsubscribe:
            stop()
    changes = [
        (round(at - t, 2), s)
        for (at, s), (_, before) in zip(statuses, [(0, "ok"), *statuses], strict=False)
        if s != before
    ]
    return {
        "port": port,
        "statuses": changes,
        "last_pose_before_s": next((round(at - t, 3) for at, _ in reversed(poses) if at < t), None),
        "poses_back_after_s": _first(poses, back, bool),
    }


async def fault(sim: Demo, app: web.Application, line: str) -> dict[str, Any]:
    """Run the fault one stdin line asks for; a bad line is answered with its error."""
    try:
        command = json.loads(line)
        kind, seconds = command["fault"], float(command["seconds"])
    except (ValueError, KeyError, TypeError) as err:
        return {"error": f"bad command {line.strip()!r}: {err}"}
    if not 0 < seconds <= MAX_SECONDS:
        return {"error": f"seconds must be within 0..{MAX_SECONDS}"}
    started = time.monotonic()
    if kind == "robot_link":
        result = await cut_robot_link(sim, app, str(command.get("robot")), seconds)
    elif kind == "overhead":
        result = await cut_overhead(sim, app, seconds)
    else:
        return {"error": f"unknown fault {kind!r} (robot_link, overhead)"}
    _LOGGER.info("soak fault %s for %.1f s: %s", kind, seconds, result)
    return {"fault": kind, "seconds": seconds, "took_s": round(time.monotonic() - started, 3)} | (
        result
    )


async def serve(options: DemoOptions) -> None:
    """Run the demo; answer faults from stdin until it closes or SIGTERM comes."""
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    loop.add_signal_handler(signal.SIGTERM, stop.set)
    reader = asyncio.StreamReader()
    await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(reader), sys.stdin)
    async with running_demo(options) as demo:
        sim = demo.sim
        ready = {
            "ready": True,
            "base_url": sim.base_url,
            "password": sim.password,
            "robots": [r.name for r in sim.robots],
            "pid": os.getpid(),
        }
        print(json.dumps(ready), flush=True)

        async def commands() -> None:
            while line := await reader.readline():
                print(json.dumps(await fault(sim, demo.app, line.decode())), flush=True)
            stop.set()

        games: dict[str, list[str]] = {"game_started": [], "game_over": []}

        def on_frame(frame: GameFrame) -> None:
            for event in frame.events:
                if event["type"] in games:
                    games[event["type"]].append(str(event["game_id"]))

        unsubscribe = demo.app[BUS].subscribe(GAME, on_frame)
        task = asyncio.create_task(commands(), name="soak-commands")
        await stop.wait()
        task.cancel()
        unsubscribe()
        print(json.dumps({"games": games}), flush=True)  # every game the server started, ended
        _LOGGER.info("soak server: stopping")


def main() -> None:
    """Parse the demo's options and serve."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=6)
    parser.add_argument("--bots", type=int, default=4)
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--data-dir", type=Path, required=True)
    parser.add_argument("--database-url", required=True)
    args = parser.parse_args()
    logging.basicConfig(level="INFO", handlers=[rate_limited_handler()])
    options = DemoOptions(
        robots=args.robots,
        bots=args.bots,
        headless=True,
        port=args.port,
        data_dir=args.data_dir,
        database_url=args.database_url,
    )
    asyncio.run(serve(options))


if __name__ == "__main__":
    main()
