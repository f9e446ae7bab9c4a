"""What recording costs the arena: the CPU of a core and the loop's tick with and without it.

The arena's load as the recorder sees it: 10 robots' poses at 30 Hz and a 30 Hz game loop whose
frames carry a snapshot of 10 players and 50 zombies, published on the real bus on one asyncio
loop; the recorder writes MCAP files into a temporary folder. The tick is a 30 Hz timer on the same
loop: its lateness (p50/p99/max) says whether recording ever holds the loop up.

Both conditions run in the same process, in short segments that alternate (without, with, with,
without, ...) for `BENCH_SECONDS` (20) each: whatever else the machine does meanwhile falls on
both alike, so the difference is the recorder's. The recorder is subscribed to the bus for the
"with" segments only (its writer thread idles in between). Prints one JSON object.
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import resource
import shutil
import statistics
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from arena.bus import GAME, POSES, Bus, GameFrame
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena.recording.reader import recording_info
from arena.recording.recorder import Recorder
from arena.recording.writer import RecordingLimits, RecordingWriter, list_recordings

ROBOTS = 10
POSE_HZ = 30.0
TICK_HZ = 30.0
DURATION_S = float(os.environ.get("BENCH_SECONDS", "20"))  # per condition
SEGMENT_S = 2.5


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


@dataclass
class _Tally:
    """One condition's segments put together."""

    seconds: float = 0.0
    cpu_s: float = 0.0
    ticks: int = 0
    late: list[float] = field(default_factory=list)
    segment_p99: list[float] = field(default_factory=list)

    def report(self) -> dict[str, object]:
        late = sorted(self.late)
        return {
            "cpu_s": round(self.cpu_s, 3),
            "core_fraction": round(self.cpu_s / self.seconds, 4),
            "tick_late_ms": {
                "p50": round(1000 * _quantile(late, 0.5), 2),
                "p99": round(1000 * _quantile(late, 0.99), 2),
                "max": round(1000 * late[-1], 2),
            },
            # The spread of the per-segment p99s: how much of the p99 is the machine's noise.
            "segment_p99_ms": {
                "min": round(1000 * min(self.segment_p99), 2),
                "median": round(1000 * statistics.median(self.segment_p99), 2),
                "max": round(1000 * max(self.segment_p99), 2),
            },
            "ticks": self.ticks,
        }


def _quantile(ordered: list[float], q: float) -> float:
    return ordered[min(len(ordered) - 1, int(len(ordered) * q))]


async def _segment(bus: Bus, first_tick: int, tally: _Tally) -> int:
    """Publish the load for SEGMENT_S; the tick's lateness and the CPU go to `tally`."""
    loop = asyncio.get_running_loop()
    late: list[float] = []
    start = loop.time()
    n = 0
    cpu0 = _cpu_s()
    while (now := loop.time()) - start < SEGMENT_S:
        due = start + n / TICK_HZ
        late.append(max(0.0, now - due))
        tick = first_tick + n
        t = time.monotonic()
        for r in range(ROBOTS):
            bus.publish(POSES, RobotPose(f"r{r}", r, Pose2D(math.cos(t + r), math.sin(t), t % 3), t,
                                         PoseSource.FUSED, seen_t=t))  # fmt: skip
        events = ({"type": "kill", "robot": "r1"},) if tick % 15 == 0 else ()
        bus.publish(GAME, GameFrame(tick, _snapshot(tick), {"state": "running"}, events))
        n += 1
        await asyncio.sleep(max(0.0, start + n / TICK_HZ - loop.time()))
    tally.cpu_s += _cpu_s() - cpu0
    tally.seconds += loop.time() - start
    tally.ticks += n
    tally.late += late
    tally.segment_p99.append(_quantile(sorted(late), 0.99))
    return first_tick + n


async def main() -> dict[str, object]:
    """Both conditions, interleaved, and the difference, as the JSON printed."""
    folder = Path(tempfile.mkdtemp(prefix="arena-bench-rec-"))
    try:
        bus = Bus()
        writer = RecordingWriter(folder, RecordingLimits())
        await asyncio.to_thread(writer.start)
        recorder = Recorder(bus, writer, 1 / 5)
        without, with_recording = _Tally(), _Tally()
        tick = 0
        pairs = max(1, round(DURATION_S / SEGMENT_S))
        for pair in range(pairs):
            # ABBA: neither condition always comes first (a machine getting busier favours none).
            for recording in (False, True) if pair % 2 == 0 else (True, False):
                if recording:
                    unsubscribe = recorder.start()
                    tick = await _segment(bus, tick, with_recording)
                    unsubscribe()
                else:
                    tick = await _segment(bus, tick, without)
        await asyncio.to_thread(writer.stop)
        files = list_recordings(folder)
        info = recording_info(folder / files[0].name)
        a, b = without.report(), with_recording.report()
        extra = b["core_fraction"] - a["core_fraction"]  # type: ignore[operator]
        p99 = (a["tick_late_ms"]["p99"], b["tick_late_ms"]["p99"])  # type: ignore[index]
        return {
            "robots": ROBOTS,
            "pose_hz": POSE_HZ,
            "tick_hz": TICK_HZ,
            "seconds_each": round(with_recording.seconds, 1),
            "segments_each": pairs,
            "without": a,
            "with_recording": b,
            "recording_core_fraction": round(extra, 4),
            "tick_p99_change_ms": round(p99[1] - p99[0], 2),
            "messages": info.messages,
            "dropped": writer.dropped,
            "bytes_per_s": round(sum(f.size for f in files) / with_recording.seconds),
            "load_average": os.getloadavg()[0],
            "cpus": os.cpu_count(),
        }
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    print(json.dumps(asyncio.run(main())))
