"""Benchmark: `arena demo`'s whole loop with 4 robots driving arcs; prints JSON on its last line.

Everything runs in this process, as `arena demo` runs it (cameras rendered in worker threads, the
real server, the TCP robots): the overhead camera's frame rate including rendering, how far every
located pose is from the simulator's truth, and the pose latency from the overhead frame's
capture (the middle of its exposure) to a `/game` client. Each frame carries its capture time
(the simulated camera's `X-Timestamp`) through detection and tracking into the game's snapshot:
each player's `seen_t` is the capture time of the newest frame in its pose (the latency's start)
and `pose_t` the time the pose is for (the truth, interpolated between frames, it is compared
with); camera poses on the bus are compared with the very frame they were located in. A pose
reaches a client in its snapshot or, for a player's own robot, in the `pose` pushed as soon as it
is tracked: the latency counts the first of them to bring a frame. Four seated `/game` clients hold the robots in the lobby (never ready, so
the game does not drive them); the bench drives them in circles through the robot gateway.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import platform
import shutil
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from arena.app.keys import BUS, ROBOTS  # noqa: E402
from arena.bus import CAMERA_POSES, CAMERA_STATS  # noqa: E402
from arena.cli.demo_run import running_demo  # noqa: E402
from arena.model.types import CameraPose, Pose2D  # noqa: E402
from arena.sim.demo.live import DemoOptions  # noqa: E402
from arena.sim.players.bots import Bot  # noqa: E402
from arena.sim.ports import free_port_block  # noqa: E402
from arena.vision.pipeline import CameraStats  # noqa: E402
from tests.demo_kit import located_error, truth_between  # noqa: E402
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


class Poses:
    """Every new pose the seated clients were sent, the first sight of each (robot, pose_t)."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, str, float, float | None, Pose2D]] = []  # arrival order
        self._seen: set[tuple[str, float]] = set()

    def add(self, row: dict) -> None:
        """A snapshot's player row or a `pose` message, arrived now."""
        if row.get("pose") is None or row.get("pose_t") is None:
            return
        key = (row["robot"], row["pose_t"])
        if key not in self._seen:
            self._seen.add(key)
            now = time.monotonic()
            self.rows.append(
                (now, row["robot"], row["pose_t"], row.get("seen_t"), Pose2D(*row["pose"]))
            )

    def clear(self) -> None:
        """Forget what came so far (the warm-up)."""
        self.rows.clear()


class Seated(Bot):
    """A `/game` client holding a robot in the lobby; it records every new pose it is sent."""

    def __init__(self, base_url: str, name: str, poses: Poses, snapshots: bool) -> None:
        """`snapshots`: also record the poses of every player in the snapshots (one client does)."""
        super().__init__(base_url, name)
        self.poses = poses
        self.snapshots = snapshots
        self.sio.on("frame", self._on_frame, namespace="/game")
        self.sio.on("pose", self._on_pose, namespace="/game")

    async def _on_frame(self, header: dict, data: bytes) -> bool:
        """Acknowledge the robot's video frame, as the player page does (the next one follows)."""
        return True

    async def _on_pose(self, message: dict) -> None:
        """The own robot's pose, pushed as soon as it is tracked."""
        self.poses.add(message)

    async def sit(self) -> None:
        """Claim a robot once one is tracked and connect to `/game` (never ready: no play)."""
        async with asyncio.timeout(60):
            while True:
                try:
                    await self.claim()
                    break
                except RuntimeError:  # no robot free yet: not all are tracked
                    await asyncio.sleep(0.5)
        await self.sio.connect(
            self.base_url,
            headers={"Cookie": self.cookie},
            namespaces=["/game"],
            transports=["websocket"],
        )

    async def _on_snapshot(self, data: dict) -> None:
        await super()._on_snapshot(data)
        if self.snapshots:
            for row in data.get("players", ()):
                self.poses.add(row)


async def run(robots: int, seconds: float, warmup: float, root: Path) -> dict:
    """Run the demo with its data in `root`, measure for `seconds` after `warmup`."""
    options = DemoOptions(robots=robots, port=free_port_block(1), data_dir=root)
    received = Poses()
    on_bus: list[CameraPose] = []
    stats: list[CameraStats] = []
    truth: dict[float, dict[str, Pose2D]] = {}
    async with running_demo(options) as demo:
        sim, app = demo.sim, demo.app
        app[BUS].subscribe(CAMERA_POSES, on_bus.append)
        app[BUS].subscribe(CAMERA_STATS, stats.append)
        # Every snapshot holds every player: one client records them; each its own `pose`.
        players = [Seated(sim.base_url, f"bench{i + 1}", received, i == 0) for i in range(robots)]
        for player in players:
            await player.sit()
        names = [r.name for r in sim.robots]
        driving = asyncio.create_task(drive(app, names, warmup + seconds))
        await asyncio.sleep(warmup)
        capture = sim.overhead.capture
        assert capture is not None
        produced0, t0 = capture.produced, time.monotonic()
        load0 = os.getloadavg()[0]
        received.clear()
        snapshots0 = players[0].stats.snapshots
        on_bus.clear()
        stats.clear()
        sim.renderer.frame_s.clear()
        while time.monotonic() < t0 + seconds:
            await asyncio.sleep(min(2.0, t0 + seconds - time.monotonic()))
            truth.update(sim.renderer.truth)  # it keeps the latest 600 frames only
        produced1, t1 = capture.produced, time.monotonic()
        snapshots = players[0].stats.snapshots - snapshots0
        await driving
        for player in players:
            await player.close()
        frame_ms = [t * 1000 for t in sim.renderer.frame_s]
    frames = sorted(truth.items())
    errors, latencies, unmatched, latest_seen = [], [], 0, {}
    for arrived, robot, pose_t, seen_t, pose in received.rows:
        true = truth_between(frames, pose_t, robot)
        if true is None:  # from before the measured window
            unmatched += 1
        else:
            errors.append(math.hypot(true[0] - pose.x, true[1] - pose.y))
        if seen_t is not None and seen_t > latest_seen.get(robot, -math.inf):
            latest_seen[robot] = seen_t  # the first pose with this frame in it
            latencies.append(arrived - seen_t)
    camera_errors = [e[0] for p in on_bus if (e := located_error(p, frames)) is not None]
    p99, camera_p99 = quantile(errors, 99), quantile(camera_errors, 99)
    p50_s, p99_s = quantile(latencies, 50), quantile(latencies, 99)
    return {
        "robots": robots,
        "seconds": seconds,
        "overhead_fps": round((produced1 - produced0) / (t1 - t0), 2),
        "located": len(errors),
        "unmatched": unmatched,
        "located_p99_m": round(p99, 5) if p99 is not None else None,
        "located_max_m": round(max(errors), 5) if errors else None,
        "camera_located_p99_m": round(camera_p99, 5) if camera_p99 is not None else None,
        "camera_unmatched": len(on_bus) - len(camera_errors),
        "pose_latency_ms": {
            "p50": round(p50_s * 1000, 1) if p50_s is not None else None,
            "p99": round(p99_s * 1000, 1) if p99_s is not None else None,
        },
        "client": "/game: the own robot's `pose` and the snapshots' players (pose, pose_t, seen_t)",
        "snapshots_per_s": round(snapshots / (t1 - t0), 1),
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
        "load_avg_1m_at_start": round(load0, 2),  # the machine is shared: both ends of the window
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
