"""Seed 002's pose datagram from poses tracked on a synthetic 1080p scene (JSON).

    python -m bench.seed002 [--frames 60] [--out DIR]

`arena track` locates the robots of the benchmark scene (sensor noise, lens distortion, motion
blur, JPEG); each camera pose becomes the `udp_format = "seed002"` datagram, which is parsed as
seed 002's robot parses it (`data[1:-1].split(',')`, float). Its centre and front corners
(corner 1 front right, corner 0 front left) are compared with the true marker's, in millimetres;
the truth is each robot's pose over the frame's exposure.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from arena.config import load_config
from arena.model.geometry import marker_object_points
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena.robots.udp import seed002_datagram
from arena.sim.overhead.scenario import benchmark_spec, write_scene
from bench.seeds import _track, _truth


def true_corners(x: float, y: float, yaw: float, size: float) -> np.ndarray:
    """Corners 0..3 of the marker (its printed +y along the robot's heading), world metres."""
    turn = yaw - math.pi / 2
    rotation = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    return marker_object_points(size)[:, :2] @ rotation.T + (x, y)


def summary(values: list[float]) -> dict[str, float]:
    """p50, p95 and max, rounded."""
    array = np.array(values) if values else np.array([math.nan])
    return {
        "p50": round(float(np.percentile(array, 50)), 2),
        "p95": round(float(np.percentile(array, 95)), 2),
        "max": round(float(array.max()), 2),
    }


def main() -> None:
    """Render, track, turn every pose into the datagram, print the errors as one JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    root = args.out or Path(tempfile.mkdtemp(prefix="arena-seed002-"))
    spec = benchmark_spec()
    scene = write_scene(root / "scene", spec, args.frames)
    config = load_config(scene.config)
    sizes = {r.name: r.marker_size_m for r in config.robots}
    arena_size = config.arena_size_m()
    poses, seconds = _track(scene.frames, scene.config, root / "poses.jsonl")
    truth = _truth(scene.truth_csv, spec)
    errors: dict[str, list[float]] = {"centre": [], "front_right": [], "front_left": []}
    for key, (tx, ty, tyaw) in truth.items():
        if key not in poses or key[0] < 10:  # the world frame locks in the first frames
            continue
        x, y, yaw = poses[key]
        robot = key[1]
        data = seed002_datagram(
            RobotPose(robot, 0, Pose2D(x, y, yaw), key[0], PoseSource.CAMERA),
            sizes[robot],
            arena_size,
        )
        cx, cy, x1, y1, x0, y0, _, _ = (float(v) for v in data.decode()[1:-1].split(","))
        corners = true_corners(tx, ty, tyaw, sizes[robot]) * 1000.0
        errors["centre"].append(math.dist((cx, cy), (tx * 1000.0, ty * 1000.0)))
        errors["front_right"].append(math.dist((x1, y1), corners[1]))
        errors["front_left"].append(math.dist((x0, y0), corners[0]))
    result = {
        "bench": "seed002_datagram",
        "frames": args.frames,
        "located": len(errors["centre"]),
        **{f"{name}_mm": summary(values) for name, values in errors.items()},
        "track_seconds": round(seconds, 1),
        "load_average": [round(v, 2) for v in os.getloadavg()],
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
