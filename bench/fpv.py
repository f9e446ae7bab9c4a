"""First-person camera benchmark: 4 simulated robots' 640x480 cameras rendered in one process.

Part 1 (capacity): 4 robots drive circles; each robot's camera renders and JPEG-encodes as fast
as it can in a worker thread of one asyncio process, all 4 at once (as `arena demo` would run
them). Prints frames per second per robot and per-frame ms (render + encode), and the same for
one robot alone as the baseline of this run (the machine is shared: compare the ratio).
Part 2 (served): the 4 cameras served by 4 live IP Webcam simulators at 15 fps and read back
over loopback by 4 MJPEG clients: the frame rate each client gets.

Run: .venv/bin/python -m bench.fpv [--seconds 8]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from arena.model.types import Pose2D
from arena.sim.fpv.camera import FpvCamera, fleet_cameras
from arena.sim.fpv.world import DEMO_WORLD
from arena.sim.ipwebcam.server import IpWebcamSim
from arena.vision.sources_http import MjpegSource

NAMES = ("r1", "r2", "r3", "r4")


def poses_now(t: float) -> dict[str, Pose2D]:
    """Four robots on circles of 0.45 m around four points of the demo arena, 0.25 m/s."""
    out = {}
    for i, name in enumerate(NAMES):
        cx, cy = (-0.55 if i % 2 else 0.55), (-0.3 if i // 2 else 0.3)
        angle = 0.25 / 0.45 * t + i * math.pi / 2
        out[name] = Pose2D(
            cx + 0.45 * math.cos(angle), cy + 0.45 * math.sin(angle), angle + math.pi / 2
        )
    return out


async def capacity(cameras: list[FpvCamera], seconds: float) -> tuple[float, list[float], float]:
    """Render with every camera at once for `seconds`: frames/s per camera, per-frame ms, and
    the process's CPU ms per frame (all threads; what other programs on the machine do not skew)."""
    times: list[float] = []
    deadline = time.monotonic() + seconds

    def one(camera: FpvCamera) -> None:
        """Render one frame and time it."""
        start = time.perf_counter()
        camera()
        times.append((time.perf_counter() - start) * 1000)

    async def loop(camera: FpvCamera) -> None:
        """Render back to back until the deadline."""
        while time.monotonic() < deadline:
            await asyncio.to_thread(one, camera)

    started, cpu = time.monotonic(), time.process_time()
    await asyncio.gather(*(loop(c) for c in cameras))
    cpu_ms = (time.process_time() - cpu) * 1000 / len(times)
    return len(times) / len(cameras) / (time.monotonic() - started), times, cpu_ms


async def served(cameras: list[FpvCamera], seconds: float, fps: float) -> list[float]:
    """Frames per second each MJPEG client gets from a live simulator per camera."""
    sims = [IpWebcamSim.live(c, fps=fps) for c in cameras]
    for sim in sims:
        await sim.start()
    counts = [0] * len(sims)

    async def read(i: int, url: str) -> None:
        """Count the frames of one stream."""
        async for _ in MjpegSource(url).frames():
            counts[i] += 1

    try:
        readers = [asyncio.create_task(read(i, s.url + "/video")) for i, s in enumerate(sims)]
        await asyncio.sleep(1.0)  # connect and settle
        before = list(counts)
        await asyncio.sleep(seconds)
        rates = [(after - b) / seconds for after, b in zip(counts, before, strict=True)]
        for task in readers:
            task.cancel()
        await asyncio.gather(*readers, return_exceptions=True)
    finally:
        for sim in sims:
            await sim.stop()
    return rates


def _ms(values: list[float]) -> dict[str, float]:
    """p50 and p99 of a list of milliseconds."""
    return {
        "p50": round(float(np.percentile(values, 50)), 2),
        "p99": round(float(np.percentile(values, 99)), 2),
    }


async def main_async(seconds: float) -> dict[str, object]:
    """Run both parts and gather the figures."""
    setup = time.perf_counter()
    cameras = list(fleet_cameras(NAMES, poses_now, DEMO_WORLD).values())
    setup_s = time.perf_counter() - setup
    one_fps, one_times, one_cpu = await capacity(cameras[:1], seconds / 2)
    four_fps, four_times, four_cpu = await capacity(cameras, seconds)
    rates = await served(cameras, seconds / 2, 15.0)
    return {
        "fps_4_robots": round(four_fps, 1),
        "frame_ms_4_robots": _ms(four_times),
        "cpu_ms_per_frame_4_robots": round(four_cpu, 2),
        "fps_1_robot_baseline": round(one_fps, 1),
        "frame_ms_1_robot": _ms(one_times),
        "cpu_ms_per_frame_1_robot": round(one_cpu, 2),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "served_fps_per_robot_at_15": [round(r, 1) for r in rates],
        "resolution": "640x480",
        "setup_s": round(setup_s, 2),
    }


def main() -> None:
    """Parse arguments, run, print one JSON line last."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=8.0)
    args = parser.parse_args()
    print(json.dumps(asyncio.run(main_async(args.seconds))))


if __name__ == "__main__":
    main()
