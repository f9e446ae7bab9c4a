"""Video relay benchmark: 10 robot cameras at 640x480, 15 fps, to 10 players and 2 operators.

Four processes on loopback, so the CPU figure is the server's alone:
- the cameras: 10 IP Webcam simulators serving pre-rendered first-person views (arena.sim.fpv.renderer) at
  --fps;
- the server: the real VideoRelay behind python-socketio on aiohttp, fed 30 Hz tracked poses per
  robot, with a namespace whose clients watch the robots their auth names (as `/game` and
  `/operator` call `relay.watch`);
- players: 10 python-socketio clients, one robot each; operators: 2 clients watching all 10.

After a warm-up a raw websocket client joins, watches a robot and never reads again. Over the
measured window the server reports its CPU time (all threads) over wall time
(`cpu_percent_of_one_core`), the relay's arrival-to-send times (a frame parsed off the camera
stream to its packet handed to engine.io, for the viewers that were free when it arrived:
`arrival_to_send_ms`; for frames that waited for a busy viewer's ack of the previous one, the
client's pace: `held_for_ack_to_send_ms`), its resident memory growth while the stalled client is
connected (`slow_client_rss_growth_mb`), and the packets queued for the stalled client. The
lateness of a 5 ms sleep on the server's loop (`loop_lag_ms`) is what a busy machine adds by
itself. Targets: CPU <= 25 %, arrival-to-send p99 <= 10 ms, memory flat.

Run: .venv/bin/python -m bench.relay [--seconds 15] [--fps 15]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import multiprocessing
import os
import sys
import time
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

ROBOTS = tuple(f"r{i}" for i in range(1, 11))
NAMESPACE = "/watch"
FRAMES_PER_ROBOT = 30


def _circle(i: int, t: float) -> Any:
    """Robot i's pose at time t, driving a circle of 0.4 m at 0.2 m/s."""
    from arena.model.types import Pose2D

    cx, cy = -0.8 + 0.4 * (i % 5), -0.3 + 0.6 * (i // 5)
    angle = 0.5 * t + i
    return Pose2D(cx + 0.4 * math.cos(angle), cy + 0.4 * math.sin(angle), angle + math.pi / 2)


def _cameras(fps: float, conn: Connection) -> None:
    """Process 1: every robot's camera, serving its own looped first-person views."""
    from arena.sim.fpv.camera import fleet_cameras
    from arena.sim.fpv.world import DEMO_WORLD
    from arena.sim.ipwebcam.server import IpWebcamSim

    poses: dict[str, Any] = {}
    cameras = fleet_cameras(ROBOTS, lambda t: poses, DEMO_WORLD)
    frames: dict[str, list[bytes]] = {name: [] for name in ROBOTS}
    for n in range(FRAMES_PER_ROBOT):
        poses = {name: _circle(i, n / fps) for i, name in enumerate(ROBOTS)}
        for name in ROBOTS:
            frames[name].append(cameras[name]())

    async def main() -> None:
        """Serve until told to stop."""
        sims = [IpWebcamSim(frames[name], fps=fps) for name in ROBOTS]
        for sim in sims:
            await sim.start()
        sizes = [len(f) for fs in frames.values() for f in fs]
        conn.send(([sim.port for sim in sims], float(np.mean(sizes))))
        await asyncio.to_thread(conn.recv)
        for sim in sims:
            await sim.stop()

    asyncio.run(main())


def _rss_mb() -> float:
    """This process's resident memory now."""
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _robots(ports: list[int]) -> list[Any]:
    """One robot per camera port."""
    from arena.config import RobotConfig

    return [
        RobotConfig(
            name=name,
            marker_id=20 + i,
            marker_size_m=0.08,
            marker_height_m=0.1,
            wheel_radius_m=0.03,
            wheel_distance_m=0.12,
            agent_id=i + 1,
            camera=f"http://127.0.0.1:{port}/video",
            camera_latency_s=0.1,
        )
        for i, (name, port) in enumerate(zip(ROBOTS, ports, strict=True))
    ]


class _RelayServer:
    """The relay behind Socket.IO, a namespace whose clients watch what their auth names, and
    30 Hz tracked poses of every robot on a bus, as the tracker publishes them."""

    def __init__(self, ports: list[int]) -> None:
        """Build the server (not listening yet)."""
        import socketio
        from aiohttp import web

        from arena.bus import POSES, Bus
        from arena.hub.relay import VideoRelay

        # Long pings: the stalled client must stay connected through the window (the relay, not
        # the ping timeout, is what keeps it from piling up frames).
        self.sio = socketio.AsyncServer(
            async_mode="aiohttp", logger=False, ping_interval=60, ping_timeout=60
        )
        self.app = web.Application()
        self.sio.attach(self.app)
        self.relay = VideoRelay(self.sio, _robots(ports))
        self.bus = Bus()
        self.bus.subscribe(POSES, self.relay.add_pose)
        self.watching: dict[str, list[Any]] = {}
        self.sio.on("connect", self._connect, namespace=NAMESPACE)
        self.sio.on("disconnect", self._disconnect, namespace=NAMESPACE)
        self._marks: dict[str, Any] = {}
        self.lags_ms: list[float] = []

    async def _connect(self, sid: str, environ: dict, auth: Any = None) -> None:
        """Watch the robots the client names."""
        names = (auth or {}).get("robots", [])
        self.watching[sid] = [self.relay.watch(name, sid, NAMESPACE) for name in names]

    async def _disconnect(self, sid: str, reason: Any = None) -> None:
        """Stop its videos."""
        for unwatch in self.watching.pop(sid, []):
            unwatch()

    async def poses(self) -> None:
        """Every robot's tracked pose at 30 Hz."""
        from arena.bus import POSES
        from arena.model.types import PoseSource, RobotPose

        while True:
            t = time.monotonic()
            for i, name in enumerate(ROBOTS):
                self.bus.publish(
                    POSES, RobotPose(name, 20 + i, _circle(i, t), t, PoseSource.CAMERA)
                )
            await asyncio.sleep(1 / 30)

    async def probe(self) -> None:
        """The event loop's lateness waking a 5 ms sleep: what the busy machine adds by itself."""
        while True:
            start = time.monotonic()
            await asyncio.sleep(0.005)
            self.lags_ms.append((time.monotonic() - start - 0.005) * 1e3)

    def mark(self) -> None:
        """Start the measured window."""
        self.relay.send_delays_ms.clear()
        self.relay.held_delays_ms.clear()
        self.lags_ms.clear()
        self._marks = {"cpu": time.process_time(), "wall": time.monotonic(),
                       "rss": _rss_mb(), "stats": self.relay.stats()}  # fmt: skip

    def report(self) -> dict[str, Any]:
        """What the window measured (the stalled client is the last to have connected)."""
        from arena.hub.engineio_compat import backlog

        marks, end = self._marks, self.relay.stats()
        wall = time.monotonic() - marks["wall"]
        queued = {sid: backlog(self.sio, sid, NAMESPACE) for sid in self.watching}
        return {
            "cpu_percent": 100 * (time.process_time() - marks["cpu"]) / wall,
            "delays_ms": list(self.relay.send_delays_ms),
            "held_ms": list(self.relay.held_delays_ms),
            "lags_ms": list(self.lags_ms),
            "rss_mb": (marks["rss"], _rss_mb()),
            "frames_in": sum(end[r]["frames"] - marks["stats"][r]["frames"] for r in ROBOTS),
            "pulls": {r: end[r]["pulls"] for r in ROBOTS},
            "stalled_queued_packets": queued[list(self.watching)[-1]],
            "most_queued_packets": max(queued.values()),
            "wall_s": wall,
        }


def _server(ports: list[int], conn: Connection) -> None:
    """Process 2: the relay server; measures itself between `mark` and `report`."""
    from aiohttp import web

    async def main() -> None:
        """Serve, answer the orchestrator's commands, stop."""
        server = _RelayServer(ports)
        runner = web.AppRunner(server.app)
        await runner.setup()
        await web.TCPSite(runner, "127.0.0.1", 0).start()
        feeder = asyncio.create_task(server.poses())
        prober = asyncio.create_task(server.probe())
        conn.send(runner.addresses[0][1])
        while (command := await asyncio.to_thread(conn.recv)) != "stop":
            if command == "mark":
                server.mark()
                conn.send("marked")
            else:
                conn.send(server.report())
        feeder.cancel()
        prober.cancel()
        await server.relay.stop()
        await runner.cleanup()

    asyncio.run(main())


def _viewers(url: str, plans: list[list[str]], conn: Connection) -> None:
    """Process 3 and 4: python-socketio clients that watch, count and acknowledge frames."""
    import socketio

    async def main() -> None:
        """Connect every client, count between `mark` and `report`."""
        counts = [0] * len(plans)
        clients = []
        for n, robots in enumerate(plans):
            client = socketio.AsyncClient()

            def on_frame(header: dict, data: bytes, n: int = n) -> bool:
                counts[n] += 1
                return True

            client.on("frame", on_frame, namespace=NAMESPACE)
            await client.connect(url, namespaces=[NAMESPACE], transports=["websocket"],
                                 auth={"robots": robots})  # fmt: skip
            clients.append(client)
        conn.send("connected")
        while (command := await asyncio.to_thread(conn.recv)) != "stop":
            if command == "mark":
                start, started = list(counts), time.monotonic()
                conn.send("marked")
            else:
                wall = time.monotonic() - started
                conn.send([(c - s) / wall for c, s in zip(counts, start, strict=True)])
        for client in clients:
            await client.disconnect()

    asyncio.run(main())


async def _stalled(port: int) -> Any:
    """A raw engine.io websocket that watches r1 and never reads again."""
    import aiohttp

    http = aiohttp.ClientSession()
    ws = await http.ws_connect(f"http://127.0.0.1:{port}/socket.io/?EIO=4&transport=websocket")
    assert (await ws.receive_str()).startswith("0")
    await ws.send_str(f'40{NAMESPACE},{{"robots": ["r1"]}}')
    return http, ws


def _percentiles(values: list[float]) -> dict[str, Any]:
    """p50, p99, max and count."""
    if not values:
        return {"p50": None, "p99": None, "max": None, "n": 0}
    return {"p50": round(float(np.percentile(values, 50)), 2),
            "p99": round(float(np.percentile(values, 99)), 2),
            "max": round(float(np.max(values)), 2), "n": len(values)}  # fmt: skip


async def main() -> None:
    """Start the four processes, warm up, add the stalled client, measure, print JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=15.0)
    parser.add_argument("--fps", type=float, default=15.0)
    parser.add_argument("--warmup", type=float, default=3.0)
    args = parser.parse_args()
    spawn = multiprocessing.get_context("spawn")
    pipes = {name: spawn.Pipe() for name in ("cameras", "server", "players", "operators")}

    def start(name: str, target: Any, *extra: Any) -> Any:
        process = spawn.Process(target=target, args=(*extra, pipes[name][1]), daemon=True)
        process.start()
        return process

    async def ask(name: str, message: Any = None) -> Any:
        if message is not None:
            pipes[name][0].send(message)
        return await asyncio.to_thread(pipes[name][0].recv)

    processes = [start("cameras", _cameras, args.fps)]
    ports, jpeg_bytes = await ask("cameras")
    processes.append(start("server", _server, ports))
    port = await ask("server")
    url = f"http://127.0.0.1:{port}"
    processes.append(start("players", _viewers, url, [[name] for name in ROBOTS]))
    processes.append(start("operators", _viewers, url, [list(ROBOTS), list(ROBOTS)]))
    await ask("players")
    await ask("operators")
    await asyncio.sleep(args.warmup)
    http, ws = await _stalled(port)
    await asyncio.sleep(1.0)  # its first frame (and the ack timeouts) under way
    for name in ("server", "players", "operators"):
        await ask(name, "mark")
    await asyncio.sleep(args.seconds)
    server = await ask("server", "report")
    players = await ask("players", "report")
    operators = await ask("operators", "report")
    for name in ("players", "operators"):
        pipes[name][0].send("stop")
    pipes["server"][0].send("stop")
    pipes["cameras"][0].send("stop")
    await ws.close()
    await http.close()
    for process in processes:
        process.join(10)
    rss0, rss1 = server["rss_mb"]
    result = {
        "machine": {"cpus": os.cpu_count(), "load_average_1m": round(os.getloadavg()[0], 2)},
        "robots": len(ROBOTS),
        "resolution": "640x480",
        "camera_fps": args.fps,
        "jpeg_kb_mean": round(jpeg_bytes / 1024, 1),
        "players": len(players),
        "operators_watching_all": len(operators),
        "seconds": round(server["wall_s"], 2),
        "frames_in_per_s": round(server["frames_in"] / server["wall_s"], 1),
        "pulls_per_robot": sorted(set(server["pulls"].values())),
        "player_fps": {"min": round(min(players), 2), "mean": round(float(np.mean(players)), 2)},
        "operator_fps_all_robots": [round(v, 1) for v in operators],
        "sends_per_s": round(
            (len(server["delays_ms"]) + len(server["held_ms"])) / server["wall_s"], 1
        ),
        "cpu_percent_of_one_core": round(server["cpu_percent"], 1),
        "arrival_to_send_ms": _percentiles(server["delays_ms"]),
        "held_for_ack_to_send_ms": _percentiles(server["held_ms"]),
        "loop_lag_ms": _percentiles(server["lags_ms"]),
        "slow_client_rss_growth_mb": round(rss1 - rss0, 2),
        "server_rss_mb": round(rss1, 1),
        "slow_client_queued_packets": server["stalled_queued_packets"],
        "most_queued_packets_any_client": server["most_queued_packets"],
        "targets": {"cpu_percent_of_one_core_max": 25, "arrival_to_send_p99_ms_max": 10},
    }
    print(json.dumps(result))


if __name__ == "__main__":
    asyncio.run(main())
