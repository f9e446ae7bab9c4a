"""Two live 1080p cameras into one tracker: each camera's frame rate and frame-to-pose latency.

    python -m bench.multicam_live [--fps 30] [--seconds 30] [--frames 30]

Two IP Webcam simulators, each in a child process of its own (the "phones"), serve the two
cameras' rendered frames of bench.multicam's arena (origin marker in the overlap, 11 robots)
in a loop at --fps. Two CameraTasks (the live pipeline, one per camera, as `arena serve` runs
them) feed one Tracker, whose poses go out through the real bus and `/state` broadcaster to a
python-socketio client in a third process. Per camera: the achieved frame rate, and
`pose_to_client_ms` from the simulator starting to send a frame to that frame's first tracked
pose arriving at the client (matched by the capture time the pose carries; one monotonic clock
for every process). The serving, broadcasting and client helpers are bench.live's.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from arena.app.keys import BUS
from arena.bus import POSES
from arena.cli.serve import event_loop_factory
from arena.config import load_config
from arena.model.types import CameraPose, RobotPose
from arena.sim.overhead.multi import side_by_side, write_multi_camera
from arena.sim.overhead.scene import FloorMarker
from arena.tracking import Tracker
from arena.vision.pipeline import CameraStats, CameraTask
from arena.vision.sources_http import MjpegSource
from bench.live import _percentiles, _serve, _state_client, _state_server
from bench.multicam import robots

ORIGIN = (FloorMarker(10, 0.0, 0.0, 0.15),)  # in the overlap: both cameras lock on it alone


async def _run(root: Path, fps: float, seconds: float) -> dict:
    written_config = load_config(root / "arena.toml")
    spawn = multiprocessing.get_context("spawn")
    servers, pipes, ports = {}, {}, {}
    for camera in written_config.cameras:
        parent, child = spawn.Pipe()
        process = spawn.Process(
            target=_serve, args=(str(root / camera.name), fps, child), daemon=True
        )
        process.start()
        servers[camera.name], pipes[camera.name] = process, parent
        ports[camera.name] = await asyncio.to_thread(parent.recv)
    runner, state_port = await _state_server()
    bus = runner.app[BUS]
    to_client, client_end = spawn.Pipe()
    client = spawn.Process(
        target=_state_client, args=(f"http://127.0.0.1:{state_port}", client_end), daemon=True
    )
    client.start()
    await asyncio.to_thread(to_client.recv)  # connected
    frame_of: dict[float, tuple[str, int]] = {}  # a pose's capture time -> (camera, frame)
    published: set[float] = set()

    def on_robot_pose(pose: RobotPose) -> None:
        published.add(pose.t)
        bus.publish(POSES, pose)

    tracker = Tracker(written_config, on_robot_pose)

    def on_pose(pose: CameraPose) -> None:
        frame_of.setdefault(pose.t, (pose.camera, pose.frame))
        tracker.add_camera_pose(pose)

    locked = {c.name: asyncio.Event() for c in written_config.cameras}

    def on_stats(value: CameraStats) -> None:
        if value.origin_locked:
            locked[value.camera].set()

    tasks = {
        c.name: CameraTask(
            written_config,
            c,
            on_pose,
            on_stats,
            source=MjpegSource(f"http://127.0.0.1:{ports[c.name]}/video"),
            stats_interval_s=0.25,
        )
        for c in written_config.cameras
    }
    for task in tasks.values():
        await task.start()
    try:
        await asyncio.wait_for(asyncio.gather(*(e.wait() for e in locked.values())), 60.0)
        start_t = time.monotonic()
        before = {name: task.stats().frames for name, task in tasks.items()}
        await asyncio.sleep(seconds)
        after = {name: task.stats() for name, task in tasks.items()}
    finally:
        for task in tasks.values():
            await task.stop()
        sent = {}
        for name, parent in pipes.items():
            parent.send("stop")
            sent[name] = await asyncio.to_thread(parent.recv)
            servers[name].join(5)
        to_client.send("stop")
        arrived = await asyncio.to_thread(to_client.recv)
        client.join(5)
        await runner.cleanup()
    latency = _latency(frame_of, arrived, sent, start_t)
    return {
        name: {
            "achieved_fps": round((after[name].frames - before[name]) / seconds, 2),
            "dropped_frames": after[name].dropped_frames,
            "pose_to_client_ms": _percentiles(latency[name]),
            "status": after[name].status.value,
        }
        for name in tasks
    }


def _latency(
    frame_of: dict[float, tuple[str, int]],
    arrived: dict[float, float],
    sent: dict[str, list[float]],
    since: float,
) -> dict[str, list[float]]:
    """Per camera, milliseconds from sending a frame to its first pose at the client."""
    latency: dict[str, list[float]] = {name: [] for name in sent}
    for t, (name, seq) in frame_of.items():
        at = arrived.get(round(t, 6))  # /state sends times to the microsecond
        if t < since or at is None or not 0 < seq <= len(sent[name]):
            continue
        latency[name].append((at - sent[name][seq - 1]) * 1e3)
    return latency


def main() -> None:
    """Render, serve, measure; one JSON line last."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--frames", type=int, default=30, help="distinct frames served in a loop")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as temp:
        root = Path(temp)
        write_multi_camera(root, side_by_side(robots(args.frames, 30.0), ORIGIN), args.frames)
        # On uvloop where it is installed, as `arena serve` runs (its event_loop_factory).
        with asyncio.Runner(loop_factory=event_loop_factory()) as runner:
            cameras = runner.run(_run(root, args.fps, args.seconds))
    p99s = [c["pose_to_client_ms"]["p99"] for c in cameras.values()]
    result = {
        "bench": "multicam_live",
        "served_fps": args.fps,
        "seconds": args.seconds,
        "cameras": cameras,
        "worst_p99_ms": None if None in p99s else max(p99s),
        "targets": {"achieved_fps": 30, "pose_to_client_ms_p99": 35},
        "load_average": [round(v, 2) for v in os.getloadavg()],
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
