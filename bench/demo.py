"""Benchmark: `arena demo`'s whole loop with 4 robots driving arcs; prints JSON on its last line.

Everything runs in this process, as `arena demo` runs it (cameras rendered in worker threads, the
real server, the TCP robots): the overhead camera's frame rate including rendering, how far every
located pose is from the simulator's truth, and the pose latency from the overhead frame's
capture (the middle of its exposure) to a Socket.IO client of the server. The client subscribes
to `/state`'s camera poses (each one carries its robot and position); a pose's frame is the
rendered one, in the 0.25 s before it arrived, whose true pose it is nearest (frames carry no
timestamp over MJPEG, as from a phone), and that frame's capture time is the latency's start.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import shutil
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import socketio  # noqa: E402

from arena.bus import CAMERA_POSES, CAMERA_STATS  # noqa: E402
from arena.cli.demo_run import running_demo  # noqa: E402
from arena.keys import BUS, ROBOTS  # noqa: E402
from arena.model.types import CameraPose, Pose2D  # noqa: E402
from arena.sim.demo import DemoOptions  # noqa: E402
from arena.sim.ports import free_port_block  # noqa: E402
from arena.vision.pipeline import CameraStats  # noqa: E402
from tests.demo_kit import located_error  # noqa: E402
from tests.pg import make_temp_root  # noqa: E402


def quantile(values: list[float], q: int) -> float | None:
    """The q-th percentile (inclusive method), None without values."""
    if not values:
        return None
    if len(values) == 1:
        return values[0]
    return statistics.quantiles(sorted(values), n=100, method="inclusive")[q - 1]


async def drive(app: object, names: list[str], seconds: float) -> None:
    """Each robot drives circles of its own radius (0.15..0.3 m at 0.14 m/s), at 10 Hz."""
    gateway = app[ROBOTS].gateway  # type: ignore[index]
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for i, name in enumerate(names):
            turn = (2.0 - 0.3 * i) * (1 if i % 2 else -1)
            gateway.drive(name, 5.0 - turn, 5.0 + turn, ttl_s=0.3)
        await asyncio.sleep(0.1)


async def run(robots: int, seconds: float, warmup: float, root: Path) -> dict:
    """Run the demo with its data in `root`, measure for `seconds` after `warmup`."""
    options = DemoOptions(robots=robots, port=free_port_block(1), data_dir=root)
    received: list[tuple[float, CameraPose]] = []
    on_bus: list[CameraPose] = []
    stats: list[CameraStats] = []
    async with running_demo(options) as demo:
        sim, app = demo.sim, demo.app
        app[BUS].subscribe(CAMERA_POSES, on_bus.append)
        app[BUS].subscribe(CAMERA_STATS, stats.append)
        client = socketio.AsyncClient(reconnection=False)

        @client.on("diff", namespace="/state")
        def on_diff(diff: dict) -> None:
            now = time.monotonic()
            for p in diff.get("camera_poses", ()):
                pose = Pose2D(p["pose"]["x"], p["pose"]["y"], p["pose"]["yaw"])
                camera_pose = CameraPose(
                    p["robot"], p["marker_id"], pose, p["t"], p["frame"], p["camera"]
                )
                received.append((now, camera_pose))

        await client.connect(sim.urls()["home"].rstrip("/"), namespaces=["/state"])
        names = [r.name for r in sim.robots]
        driving = asyncio.create_task(drive(app, names, warmup + seconds))
        await asyncio.sleep(warmup)
        capture = sim.overhead.capture
        assert capture is not None
        produced0, t0 = capture.produced, time.monotonic()
        received.clear()
        on_bus.clear()
        stats.clear()
        sim.renderer.frame_s.clear()
        await asyncio.sleep(seconds)
        produced1, t1 = capture.produced, time.monotonic()
        await driving
        await client.disconnect()
        truth = list(sim.renderer.truth)
        frame_ms = [t * 1000 for t in sim.renderer.frame_s]
    errors, latencies = [], []
    for arrived, pose in received:
        match = located_error(pose, truth)
        if match is not None:
            errors.append(match[0])
            latencies.append(arrived - match[1])
    p99 = quantile(errors, 99)
    p50_ms, p99_ms = quantile(latencies, 50), quantile(latencies, 99)
    return {
        "robots": robots,
        "seconds": seconds,
        "overhead_fps": round((produced1 - produced0) / (t1 - t0), 2),
        "located": len(errors),
        "unmatched": len(received) - len(errors),
        "located_p99_m": round(p99, 5) if p99 is not None else None,
        "located_max_m": round(max(errors), 5) if errors else None,
        "pose_latency_ms": {
            "p50": round(p50_ms * 1000, 1) if p50_ms is not None else None,
            "p99": round(p99_ms * 1000, 1) if p99_ms is not None else None,
        },
        "client": "/state camera_poses",
        "poses_on_bus_per_s": round(len(on_bus) / (t1 - t0), 1),
        "render_ms_p50": round(quantile(frame_ms, 50) or 0.0, 1),
        "pipeline": {
            "fps": stats[-1].fps if stats else None,
            "decode_ms": stats[-1].decode_ms if stats else None,
            "detect_ms": stats[-1].detect_ms if stats else None,
            "locate_ms": stats[-1].locate_ms if stats else None,
            "latency_ms": stats[-1].latency_ms if stats else None,
            "dropped_frames": stats[-1].dropped_frames if stats else None,
        },
        "cpus": os.cpu_count(),
        "load_avg_1m": round(os.getloadavg()[0], 2),
        "python": platform.python_version(),
    }


def main() -> None:
    """Parse arguments, run, print the JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=4)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--warmup", type=float, default=5.0)
    args = parser.parse_args()
    root = make_temp_root("arena-bench-demo-")  # reachable by PostgreSQL's own user
    try:
        result = asyncio.run(run(args.robots, args.seconds, args.warmup, root))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
