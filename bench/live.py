"""Live localization benchmark: 1080p, 10 robots, IP Webcam simulator over loopback; prints JSON.

Part 1 serves pre-rendered synthetic frames from a child process (the "phone") at --fps and runs
one CameraTask on them: achieved fps, capture-to-publish latency (capture = the simulator starts
writing the frame; publish = the first tracked RobotPose of that frame leaving the Tracker, i.e.
decode, detection, location and fusion), dropped frames. The poses go out through the real bus
and `/state` broadcaster to a python-socketio client in a third process: `pose_to_client_ms` runs
from the simulator starting to send a frame to that frame's first pose arriving at the client
(matched by the frame's capture time, which the pose carries; one monotonic clock for all three
processes); `publish_to_client_ms` is the broadcaster's and the socket's share of it.
Frames are JPEGs of the benchmark scene (quality 70, ~200 KB), served in a loop.
Part 2 covers one driving robot's marker for 1 s while its (noisy) wheel odometry keeps coming
and reports the tracker's worst position error during the occlusion.

`stages_ms` splits each measured frame's time by the pipeline's own counters (CameraTask's
FrameTiming): the send to the whole frame's arrival, the wait for a thread, decoding, detection
and location, the hand-back to the event loop; `decode_cpu` and `process_cpu` are those threads'
CPU milliseconds per frame, which show a change even on a busy machine.

Run: .venv/bin/python -m bench.live [--fps 30] [--seconds 60] [--no-occlusion]
"""

from __future__ import annotations

import argparse
import asyncio
import csv
import gc
import io
import itertools
import json
import math
import multiprocessing
import os
import sys
import tempfile
import time
from multiprocessing.connection import Connection
from pathlib import Path

import numpy as np
import socketio
from aiohttp import web

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from arena.app.bus import bus_context
from arena.app.keys import BUS, SIO, STATE
from arena.app.namespaces import namespaces_service
from arena.bus import POSES, Bus
from arena.cli.serve import event_loop_factory
from arena.cli.track_run import OfflineTracker
from arena.config import load_config
from arena.hub.broadcaster import NAMESPACE as STATE_NAMESPACE
from arena.hub.engine import ArenaSocketServer
from arena.model.types import CameraPose, OdometrySample, RobotPose
from arena.sim.overhead.occlusion import cover_marker
from arena.sim.overhead.scenario import benchmark_spec, write_scene
from arena.tracking import Tracker
from arena.tracking.odometry_csv import OdometryLog
from arena.vision.camera_model import CameraModel
from arena.vision.pipeline import CameraStats, CameraTask, FrameTiming
from arena.vision.processor import FrameProcessor
from arena.vision.sources_http import MjpegSource
from arena.vision.sources_local import ImageFolderSource
from arena.vision.status import status_text


def _serve(frames_dir: str, fps: float, conn: Connection) -> None:
    """Child process: serve the folder's JPEGs as IP Webcam; report send times when told to stop."""
    from arena.sim.ipwebcam.server import IpWebcamSim

    jpegs = [p.read_bytes() for p in sorted(Path(frames_dir).glob("*.jpg"))]
    sent: list[float] = []

    async def main() -> None:
        """Serve until told to stop."""
        sim = IpWebcamSim(jpegs, fps=fps, on_frame=lambda index, t: sent.append(t))
        await sim.start()
        conn.send(sim.port)
        await asyncio.to_thread(conn.recv)
        await sim.stop()

    asyncio.run(main())
    conn.send(sent)


def _state_client(url: str, conn: Connection) -> None:
    """Child process: a `/state` client; reports when each pose time first arrived."""
    arrived: dict[float, float] = {}

    async def main() -> None:
        """Read diffs until told to stop."""
        client = socketio.AsyncClient()

        def on_diff(diff: dict) -> None:
            """Note the arrival of every pose time not seen before."""
            now = time.monotonic()
            for pose in diff.get("poses", ()):
                arrived.setdefault(pose["t"], now)

        client.on("diff", on_diff, namespace=STATE_NAMESPACE)
        await client.connect(url, namespaces=[STATE_NAMESPACE], transports=["websocket"])
        conn.send("connected")
        await asyncio.to_thread(conn.recv)
        await client.disconnect()

    asyncio.run(main())
    conn.send(arrived)


async def _state_server() -> tuple[web.AppRunner, int]:
    """The bus, Socket.IO server and `/state` broadcaster of `arena serve` on a free loopback
    port (its ArenaSocketServer, whose emits write one framed packet to every idle websocket)."""
    app = web.Application()
    app[SIO] = ArenaSocketServer()
    app[SIO].attach(app)
    app[BUS] = Bus()
    app.cleanup_ctx.extend([bus_context, namespaces_service(STATE).context])
    runner = web.AppRunner(app)
    await runner.setup()
    site = web.TCPSite(runner, "127.0.0.1", 0)
    await site.start()
    return runner, runner.addresses[0][1]


class _TimedProcessor(FrameProcessor):
    """The real processor, recording each frame's detect + locate time (decoding is done
    beforehand in the camera task's decode thread)."""

    def __init__(self, *args, **kwargs) -> None:
        """Create the processor with an empty timing list."""
        super().__init__(*args, **kwargs)
        self.times_ms: list[float] = []

    def process_image(self, image, t: float, seq: int):
        """Process and record the time taken."""
        start = time.perf_counter()
        result = super().process_image(image, t, seq)
        self.times_ms.append((time.perf_counter() - start) * 1e3)
        return result


async def _live(scene, fps: float, seconds: float) -> dict:
    """Part 1: serve the scene from a child process and measure one live CameraTask."""
    config = load_config(scene.config)
    parent, child = multiprocessing.get_context("spawn").Pipe()
    server = multiprocessing.get_context("spawn").Process(
        target=_serve, args=(str(scene.frames), fps, child), daemon=True
    )
    server.start()
    port = await asyncio.to_thread(parent.recv)
    runner, state_port = await _state_server()
    bus = runner.app[BUS]
    to_client, client_end = multiprocessing.get_context("spawn").Pipe()
    client = multiprocessing.get_context("spawn").Process(
        target=_state_client, args=(f"http://127.0.0.1:{state_port}", client_end), daemon=True
    )
    client.start()
    await asyncio.to_thread(to_client.recv)  # connected
    published: dict[int, tuple[float, float]] = {}  # seq -> (arrival t, publish t)
    stats: list[CameraStats] = []

    frame_of: dict[float, int] = {}

    def on_robot_pose(pose: RobotPose) -> None:
        """Record when a frame's first tracked pose was published."""
        seq = frame_of.get(pose.t)
        if seq is not None:
            published.setdefault(seq, (pose.t, time.monotonic()))
        bus.publish(POSES, pose)

    tracker = Tracker(config, on_robot_pose)  # publish = the tracked pose leaves the tracker

    def on_pose(pose: CameraPose) -> None:
        """Feed a camera pose to the tracker, remembering its frame."""
        frame_of[pose.t] = pose.frame
        tracker.add_camera_pose(pose)

    locked_event = asyncio.Event()

    def on_stats(value: CameraStats) -> None:
        """Keep the statistics; note when the world frame is locked."""
        stats.append(value)
        if value.origin_locked:
            locked_event.set()

    processor = _TimedProcessor(config, config.cameras[0])
    task = CameraTask(
        config,
        config.cameras[0],
        on_pose,
        on_stats,
        processor=processor,
        source=MjpegSource(f"http://127.0.0.1:{port}/video"),
        stats_interval_s=0.25,
    )
    await task.start()
    # What `arena serve` does once every service has started (arena.app.memory, its last one).
    gc.collect()
    gc.freeze()
    collections = _GcWatch()
    try:
        await asyncio.wait_for(locked_event.wait(), 30.0)
        locked = task.stats()
        first_seq = max(published) if published else 0
        collections.start()
        await asyncio.sleep(seconds)
        collections.stop()
        end = task.stats()
    finally:
        collections.stop()
        gc.unfreeze()
        await task.stop()
        parent.send("stop")
        sent = await asyncio.to_thread(parent.recv)
        server.join(5)
        to_client.send("stop")
        client_arrived = await asyncio.to_thread(to_client.recv)
        client.join(5)
        await runner.cleanup()
    window = {seq: v for seq, v in published.items() if seq > first_seq}
    capture = [(pub - sent[seq - 1]) * 1e3 for seq, (_, pub) in window.items() if seq <= len(sent)]
    arrival = [(pub - t) * 1e3 for t, pub in window.values()]
    at_client = {  # /state sends times to the microsecond
        seq: client_arrived[round(t, 6)]
        for seq, (t, _) in window.items()
        if seq <= len(sent) and round(t, 6) in client_arrived
    }
    to_client = [(at - sent[seq - 1]) * 1e3 for seq, at in at_client.items()]
    publish_to_client = [(at - window[seq][1]) * 1e3 for seq, at in at_client.items()]
    frames = end.frames - locked.frames
    timings = [f for f in task.timings() if f.seq > first_seq and f.seq <= len(sent)]
    return {
        "resolution": f"{scene_spec_size(scene)}",
        "robots": len(config.robots),
        "served_fps": fps,
        "seconds": seconds,
        "achieved_fps": round(frames / seconds, 2),
        "frames_processed": frames,
        "frames_with_poses": len(window),
        "dropped_frames": end.dropped_frames - locked.dropped_frames,
        "capture_to_publish_ms": _percentiles(capture),
        "arrival_to_publish_ms": _percentiles(arrival),
        "pose_to_client_ms": _percentiles(to_client),
        "publish_to_client_ms": _percentiles(publish_to_client),
        "detect_locate_ms": _percentiles(processor.times_ms[-frames:] if frames else []),
        "stages_ms": _stages(timings, sent),
        "gc_in_window": collections.summary(),
        "status": status_text(end.status, end.detail),
    }


class _GcWatch:
    """The garbage collector's passes while the window lasts: count per generation, longest."""

    def __init__(self) -> None:
        self.passes = [0, 0, 0]
        self.longest_ms = 0.0
        self._began = 0.0

    def start(self) -> None:
        """Watch from now on."""
        if self._callback not in gc.callbacks:
            gc.callbacks.append(self._callback)

    def stop(self) -> None:
        """Stop watching."""
        if self._callback in gc.callbacks:
            gc.callbacks.remove(self._callback)

    def _callback(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._began = time.perf_counter()
            return
        self.passes[info["generation"]] += 1
        self.longest_ms = max(self.longest_ms, (time.perf_counter() - self._began) * 1e3)

    def summary(self) -> dict:
        """Passes per generation and the longest one in milliseconds."""
        return {"passes_by_generation": self.passes, "longest_ms": round(self.longest_ms, 2)}


def _stages(timings: list[FrameTiming], sent: list[float]) -> dict:
    """The pipeline's own stage times of the measured frames: wall per stage, CPU per frame."""
    stages = {
        "send_to_arrived": [f.arrived - sent[f.seq - 1] for f in timings],
        "arrived_to_decode_start": [f.started - f.arrived for f in timings],
        "decode": [f.decoded - f.started for f in timings],
        "decoded_to_processed": [f.processed - f.decoded for f in timings],
        "processed_to_published": [f.published - f.processed for f in timings],
    }
    out = {name: _percentiles([v * 1e3 for v in values]) for name, values in stages.items()}
    out["decode_cpu"] = _percentiles([f.decode_cpu_ms for f in timings])
    out["process_cpu"] = _percentiles([f.process_cpu_ms for f in timings])
    return out


def scene_spec_size(scene) -> str:
    """Frame size of the written scene, read from its truth file."""
    spec = json.loads(scene.truth_json.read_text())["spec"]
    return f"{spec['width']}x{spec['height']}"


def _percentiles(values: list[float]) -> dict:
    """p50, p99, max and count of a list of milliseconds."""
    if not values:
        return {"p50": None, "p99": None, "max": None, "n": 0}
    return {
        "p50": round(float(np.percentile(values, 50)), 2),
        "p99": round(float(np.percentile(values, 99)), 2),
        "max": round(float(np.max(values)), 2),
        "n": len(values),
    }


async def _occlusion(root: Path) -> dict:
    """Robot r4 covered for 1 s (0.8 s driving at 0.3 m/s, then turning); noisy odometry."""
    fps, frames, hidden = 30.0, 105, range(60, 90)
    scene = write_scene(root / "occlusion", benchmark_spec(robots=4, standing=1), frames, fps)
    truth = json.loads(scene.truth_json.read_text())
    model = CameraModel.load(scene.calibration)
    rvec = np.array(truth["extrinsics"]["rvec"])
    tvec = np.array(truth["extrinsics"]["tvec"])
    covered = root / "covered"
    covered.mkdir()
    poses = {(p["frame"], p["robot"]): p for p in truth["poses"]}
    for n, path in enumerate(sorted(scene.frames.iterdir())):
        data = path.read_bytes()
        if n in hidden:
            p = poses[(n, "r4")]
            data = cover_marker(data, p["x"], p["y"], 0.1, model, rvec, tvec)
        (covered / path.name).write_bytes(data)
    config = load_config(scene.config)
    cases = {}
    for name, left_scale in (("noisy_odometry", 1.0), ("noisy_odometry_left_wheel_2pct_off", 1.02)):
        samples = _odometry(scene.odometry_csv, left_scale)
        tracker = OfflineTracker(config, config.cameras[0], model, OdometryLog(samples, {}))
        out = io.StringIO()
        await tracker.run(ImageFolderSource(covered, fps=fps), out)
        cases[name] = _occlusion_errors(out.getvalue(), poses, hidden)
    return {
        "covered_s": len(hidden) / fps,
        "frames_covered": len(hidden),
        "truth_travel_while_covered_m": round(_travel(poses, hidden, "r4"), 3),
        "wheel_noise_rad_s": 0.05,
        **cases,
    }


def _odometry(path: Path, left_scale: float) -> tuple[OdometrySample, ...]:
    """The scene's wheel speeds with 0.05 rad/s noise (and a left-wheel scale error)."""
    rng = np.random.default_rng(5)
    with path.open() as fh:
        return tuple(
            OdometrySample(
                r["robot"],
                float(r["t"]),
                float(r["omega_left"]) * left_scale + rng.normal(0, 0.05),
                float(r["omega_right"]) + rng.normal(0, 0.05),
            )
            for r in csv.DictReader(fh)
        )


def _occlusion_errors(lines: str, poses: dict, hidden: range) -> dict:
    """Worst error of r4 while covered and while seen; which sources were published."""
    errors, seen_errors, sources = [], [], set()
    for line in lines.splitlines():
        d = json.loads(line)
        if d["robot"] != "r4":
            continue
        p = poses[(d["frame"], "r4")]
        error = math.hypot(d["x"] - p["x"], d["y"] - p["y"])
        if d["frame"] in hidden:
            errors.append(error)
            sources.add(d["source"])
        else:
            seen_errors.append(error)
    return {
        "poses_while_covered": len(errors),
        "sources_while_covered": sorted(sources),
        "max_error_while_covered_m": round(max(errors), 4) if errors else None,
        "max_error_while_seen_m": round(max(seen_errors), 4) if seen_errors else None,
    }


def _travel(poses: dict, frames: range, robot: str) -> float:
    """Path length of `robot` over `frames` in the truth."""
    pts = [(poses[(n, robot)]["x"], poses[(n, robot)]["y"]) for n in frames]
    return sum(math.dist(a, b) for a, b in itertools.pairwise(pts))


async def main() -> None:
    """Run both parts and print one JSON document."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument(
        "--seconds", type=float, default=60.0, help="measured window (5 for a smoke run)"
    )
    parser.add_argument("--no-occlusion", action="store_true", help="skip part 2")
    parser.add_argument("--frames", type=int, default=60, help="distinct frames served in a loop")
    args = parser.parse_args()
    load_at_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        scene = write_scene(root / "live", benchmark_spec(robots=10, standing=3), args.frames)
        live = await _live(scene, args.fps, args.seconds)
        occlusion = None if args.no_occlusion else await _occlusion(root)
    result = {
        "machine": {
            "cpus": os.cpu_count(),
            "load_average_1m": [round(load_at_start, 2), round(os.getloadavg()[0], 2)],
        },
        "live": live,
        "occlusion": occlusion,
        "targets": {
            "achieved_fps_min": 30,
            "capture_to_publish_p50_ms_max": 25,
            "capture_to_publish_p99_ms_max": 50,
            "pose_to_client_p50_ms_max": 10,
            "pose_to_client_p99_ms_max": 20,
            "pose_to_client_max_ms_max": 100,
            "occlusion_max_error_m": 0.03,
        },
    }
    print(json.dumps(result))


if __name__ == "__main__":
    # On uvloop where it is installed, as `arena serve` runs (its event_loop_factory).
    with asyncio.Runner(loop_factory=event_loop_factory()) as runner:
        runner.run(main())
