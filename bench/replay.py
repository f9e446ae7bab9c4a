"""Does a replayed `/state` stream equal the recording: the same robots and values, the same
spacing in time? Records ROBOTS robots' poses at 30 Hz for SECONDS with the real writer, serves the
file with `arena replay`'s app, and reads `/state` with a python-socketio client on loopback.
Prints one JSON object: poses recorded and received, values that differ, and how far each received
pose's time after the first one is from its recorded time after the first one (ms)."""

from __future__ import annotations

import asyncio
import json
import math
import os
import shutil
import tempfile
import time
from pathlib import Path

import socketio
from aiohttp.test_utils import TestServer

from arena.app.replay import build_replay_app
from arena.model.jsonable import to_jsonable
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena.recording import schemas
from arena.recording.reader import recording_info
from arena.recording.recorder import pose_message
from arena.recording.writer import RecordingLimits, RecordingWriter, list_recordings

ROBOTS = 10
HZ = 30.0
SECONDS = float(os.environ.get("BENCH_SECONDS", "10"))


def _poses() -> list[tuple[int, RobotPose]]:
    out = []
    for k in range(int(SECONDS * HZ)):
        for r in range(ROBOTS):
            t = k / HZ
            pose = RobotPose(f"r{r}", r, Pose2D(math.cos(t + r), math.sin(t) * r, (t % 6) - 3),
                             1000 + t, PoseSource.CAMERA, seen_t=1000 + t)  # fmt: skip
            out.append((int(1e12 + t * 1e9) + r * 1000, pose))
    return out


def _quantiles(values: list[float]) -> dict[str, float]:
    ordered = sorted(values)
    pick = lambda q: round(ordered[min(len(ordered) - 1, int(q * len(ordered)))], 2)  # noqa: E731
    return {"p50": pick(0.5), "p99": pick(0.99), "max": round(ordered[-1], 2)}


async def main() -> dict[str, object]:
    """Record, replay, compare; the JSON printed."""
    folder = Path(tempfile.mkdtemp(prefix="arena-bench-replay-"))
    try:
        recorded = _poses()
        writer = RecordingWriter(folder, RecordingLimits())
        writer.start()
        for log_ns, pose in recorded:
            writer.put(schemas.POSES, log_ns, pose_message, pose)
        writer.stop()
        path = folder / list_recordings(folder)[0].name
        app = build_replay_app(path, recording_info(path), paused=True)
        server = TestServer(app, host="127.0.0.1")
        await server.start_server()
        arrivals: list[tuple[float, dict]] = []
        client = socketio.AsyncClient()
        client.on("diff", lambda d: arrivals.extend((time.monotonic(), p) for p in d.get("poses", [])),
                  namespace="/state")  # fmt: skip
        await client.connect(
            str(server.make_url("/")), namespaces=["/state"], transports=["websocket"]
        )
        from arena.http.replay import REPLAYER

        replayer = app[REPLAYER]
        replayer.control(seek_s=0.0, paused=False)
        while replayer.published < len(recorded):  # noqa: ASYNC110 (the replayer has no event)
            await asyncio.sleep(0.1)
        await asyncio.sleep(0.5)
        await client.disconnect()
        await server.close()
        by_key = {(p.robot, round(p.t, 6)): (ns, to_jsonable(p)) for ns, p in recorded}
        wrong, offsets = 0, []
        first_arrival = first_ns = None
        for arrived, pose in arrivals:
            match = by_key.get((pose["robot"], pose["t"]))
            if match is None or match[1] != pose:
                wrong += 1
                continue
            if first_arrival is None:
                first_arrival, first_ns = arrived, match[0]
            offsets.append(abs((arrived - first_arrival) - (match[0] - first_ns) / 1e9) * 1000)
        return {
            "robots": ROBOTS,
            "hz": HZ,
            "seconds": SECONDS,
            "recorded": len(recorded),
            "received": len(arrivals),
            "values_differing": wrong,
            "timing_error_ms": _quantiles(offsets),
            "load_average": os.getloadavg()[0],
            "cpus": os.cpu_count(),
        }
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    print(json.dumps(asyncio.run(main())))
