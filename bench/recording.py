"""What recording costs the arena: the CPU of a core and the loop's tick with and without it.

The arena's load as the recorder sees it: 10 robots' poses at 30 Hz and a 30 Hz game loop whose
frames carry a snapshot of 10 players and 50 zombies, published on the real bus on one asyncio
loop for DURATION_S; once without a recorder, once with one writing MCAP files into a temporary
folder. The tick is a 30 Hz timer on the same loop: its lateness (p50/p99/max) says whether
recording ever holds the loop up. Prints one JSON object.
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import resource
import shutil
import tempfile
import time
from pathlib import Path

from arena.bus import GAME, POSES, Bus, GameFrame
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena.recording.reader import recording_info
from arena.recording.recorder import Recorder
from arena.recording.writer import RecordingLimits, RecordingWriter, list_recordings

ROBOTS = 10
POSE_HZ = 30.0
TICK_HZ = 30.0
DURATION_S = float(os.environ.get("BENCH_SECONDS", "20"))


def _snapshot(tick: int) -> dict[str, object]:
    return {
        "tick": tick,
        "players": [
            {"robot": f"r{i}", "lives": 3, "kills": tick % 7, "pose": [i, 0.5, 0.1]}
            for i in range(ROBOTS)
        ],
        "zombies": {k: [round(math.sin(tick + j), 3) for j in range(50)] for k in ("x", "y")},
    }


def _cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


async def _run(bus: Bus) -> dict[str, float]:
    loop = asyncio.get_running_loop()
    late: list[float] = []
    start = loop.time()
    tick = 0
    cpu0 = _cpu_s()
    while (now := loop.time()) - start < DURATION_S:
        due = start + tick / TICK_HZ
        late.append(max(0.0, now - due))
        t = time.monotonic()
        for r in range(ROBOTS):
            bus.publish(POSES, RobotPose(f"r{r}", r, Pose2D(math.cos(t + r), math.sin(t), t % 3), t,
                                         PoseSource.FUSED, seen_t=t))  # fmt: skip
        events = ({"type": "kill", "robot": "r1"},) if tick % 15 == 0 else ()
        bus.publish(GAME, GameFrame(tick, _snapshot(tick), {"state": "running"}, events))
        tick += 1
        await asyncio.sleep(max(0.0, start + tick / TICK_HZ - loop.time()))
    cpu = _cpu_s() - cpu0
    late.sort()
    return {
        "cpu_s": round(cpu, 3),
        "core_fraction": round(cpu / DURATION_S, 4),
        "tick_late_ms": {
            "p50": round(1000 * late[len(late) // 2], 2),
            "p99": round(1000 * late[int(len(late) * 0.99)], 2),
            "max": round(1000 * late[-1], 2),
        },
        "ticks": tick,
    }


async def main() -> dict[str, object]:
    """Both runs and the difference, as the JSON printed."""
    without = await _run(Bus())
    folder = Path(tempfile.mkdtemp(prefix="arena-bench-rec-"))
    try:
        bus = Bus()
        writer = RecordingWriter(folder, RecordingLimits())
        await asyncio.to_thread(writer.start)
        unsubscribe = Recorder(bus, writer, 1 / 5).start()
        with_recording = await _run(bus)
        unsubscribe()
        await asyncio.to_thread(writer.stop)
        files = list_recordings(folder)
        info = recording_info(folder / files[0].name)
        extra = with_recording["core_fraction"] - without["core_fraction"]  # type: ignore[operator]
        return {
            "robots": ROBOTS,
            "pose_hz": POSE_HZ,
            "tick_hz": TICK_HZ,
            "seconds": DURATION_S,
            "without": without,
            "with_recording": with_recording,
            "recording_core_fraction": round(extra, 4),
            "messages": info.messages,
            "dropped": writer.dropped,
            "bytes_per_s": round(sum(f.size for f in files) / DURATION_S),
            "load_average": os.getloadavg()[0],
            "cpus": os.cpu_count(),
        }
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    print(json.dumps(asyncio.run(main())))
