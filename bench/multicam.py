"""Two overhead cameras over a 3.2 x 1.4 m arena, one seeing the origin, the other map markers only.

    python -m bench.multicam [--frames 90] [--out DIR]

Both cameras are the synthetic 1080p scene's (2 m up, lens distortion, motion blur, noise, JPEG),
side by side above x = -0.8 and x = +0.8 m with about 0.9 m of overlap. The origin marker lies
where only the left camera sees it; seven map markers (positions unknown to the system) lie over
the floor, two in the overlap. `arena track --config arena.toml` (no SOURCE) maps them from
both cameras' first frames, places each camera by every floor marker it sees, and tracks every
robot into one set of tracks: standing robots over the whole arena, one of them where only the
left camera sees it and one where only the right does, and one driving through the overlap.
Figures against the truth at each frame's capture time (mid-exposure), in millimetres and
degrees: position and yaw RMSE over every pose, the crossing robot's largest error, the
standing single-camera robots' jitter (RMS distance from their mean pose).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from arena.model.types import Pose2D
from arena.sim.overhead.multi import side_by_side, write_multi_camera
from arena.sim.overhead.scene import DriveSegment, FloorMarker, ScriptedRobot

REPO = Path(__file__).resolve().parent.parent
ORIGIN = FloorMarker(10, -1.1, 0.0, 0.15)  # the left camera sees it, the right one does not
MAP = (
    FloorMarker(20, -0.25, 0.45, 0.15),
    FloorMarker(21, 0.25, -0.45, 0.15),
    FloorMarker(22, 1.15, 0.45, 0.15),
    FloorMarker(23, 1.15, -0.45, 0.15),
    FloorMarker(24, -1.15, -0.5, 0.15),
    FloorMarker(25, 0.85, 0.0, 0.15),
    FloorMarker(26, 1.45, 0.55, 0.15),
)
STANDING = (
    (-1.4, 0.3),  # the left camera's alone
    (-0.8, -0.3),
    (-0.7, 0.4),
    (-0.3, -0.35),
    (0.0, 0.3),
    (0.05, -0.3),
    (0.45, 0.35),
    (0.7, -0.3),
    (0.8, 0.35),
    (1.4, 0.15),  # the right camera's alone
)
ONE_CAMERA = ("s1", "s10")
CROSSING = "c1"


def robots(frames: int, fps: float) -> tuple[ScriptedRobot, ...]:
    """The standing robots s1.. and the crossing robot c1 (x -0.6 -> 0.6 along y = 0)."""
    standing = tuple(
        ScriptedRobot(f"s{i + 1}", 31 + i, Pose2D(x, y, 0.7 * i - 3.0))
        for i, (x, y) in enumerate(STANDING)
    )
    duration = frames / fps
    speed = 1.2 / duration
    crossing = ScriptedRobot(
        CROSSING, 45, Pose2D(-0.6, 0.0, 0.0), (DriveSegment(duration + 1.0, speed, 0.0),)
    )
    return (*standing, crossing)


def _truth(path: Path) -> dict[tuple[int, str], dict[str, str]]:
    with path.open() as fh:
        return {(int(r["frame"]), r["robot"]): r for r in csv.DictReader(fh)}


def _rms(values: list[float]) -> float:
    return float(math.sqrt(np.mean(np.square(values)))) if values else math.nan


def evaluate(poses: Path, truth_csv: Path) -> dict[str, object]:
    """The figures from `arena track`'s lines and the scene's truth."""
    truth = _truth(truth_csv)
    position, yaw, crossing = [], [], []
    standing: dict[str, list[tuple[float, float]]] = {name: [] for name in ONE_CAMERA}
    seen_by: dict[str, list[float]] = {}
    lines = 0
    for text in poses.read_text().splitlines():
        line = json.loads(text)
        lines += 1
        row = truth[(line["frame"], line["robot"])]
        # The world's origin is the origin marker's centre (its axes the scene's).
        x, y = float(row["x"]) - ORIGIN.x, float(row["y"]) - ORIGIN.y
        error = math.hypot(line["x"] - x, line["y"] - y)
        position.append(error * 1e3)
        yaw.append(math.degrees(abs(math.remainder(line["yaw"] - float(row["yaw"]), math.tau))))
        seen_by.setdefault(row["seen_by"] or "none", []).append(error * 1e3)
        if line["robot"] == CROSSING:
            crossing.append(error * 1e3)
        if line["robot"] in standing:
            standing[line["robot"]].append((line["x"], line["y"]))
    jitter = {}
    for name, xy in standing.items():
        array = np.array(xy)
        jitter[name] = round(
            float(np.sqrt(np.mean(np.sum((array - array.mean(axis=0)) ** 2, axis=1)))) * 1e3, 4
        )
    return {
        "lines": lines,
        "position_rmse_mm": round(_rms(position), 3),
        "position_max_mm": round(max(position), 3),
        "yaw_rmse_deg": round(_rms(yaw), 4),
        "crossing_max_mm": round(max(crossing), 3) if crossing else None,
        "crossing_lines": len(crossing),
        "one_camera_jitter_mm": jitter,
        "rmse_mm_by_cameras": {k: round(_rms(v), 3) for k, v in sorted(seen_by.items())},
    }


def main() -> None:
    """Render, track, compare; one JSON line last."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=90, help="frames per camera (90: 3 s)")
    parser.add_argument("--out", type=Path, help="keep the scene here (default: a temp dir)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as temp:
        root = args.out or Path(temp)
        cameras = side_by_side(robots(args.frames, 30.0), (ORIGIN, *MAP))
        world = [f"map_markers = [{', '.join(str(m.marker_id) for m in MAP)}]"]
        world.append("map_marker_size_m = 0.15")
        start = time.perf_counter()
        written = write_multi_camera(root, cameras, args.frames, world_lines=world)
        rendered_s = time.perf_counter() - start
        out = root / "poses.jsonl"
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "arena", "track", "--config", "arena.toml", "--out", str(out)],
            cwd=root,
            env={**os.environ, "PYTHONPATH": str(REPO)},
            capture_output=True,
            text=True,
            check=False,
        )
        tracked_s = time.perf_counter() - start
        print(done.stderr.strip(), file=sys.stderr)
        if done.returncode:
            raise SystemExit(f"arena track failed ({done.returncode})")
        figures = evaluate(out, written.truth_csv)
    result = {
        "bench": "multicam",
        "cameras": len(cameras),
        "frames": args.frames,
        "arena_m": [3.2, 1.4],
        **figures,
        "targets": {
            "position_rmse_mm": 0.5,
            "yaw_rmse_deg": 0.05,
            "crossing_max_mm": 2.0,
            "one_camera_jitter_mm": 0.05,
        },
        "render_s": round(rendered_s, 1),
        "track_s": round(tracked_s, 1),
        "load_average": [round(v, 2) for v in os.getloadavg()],
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
