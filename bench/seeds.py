"""The seeds' arenas as they are, tracked by `arena track` on synthetic 1080p scenes (JSON).

    python -m bench.seeds [--frames 150] [--out DIR]

Part `dictionary`: frames showing seed 001's printed markers (`extendDictionary(32, 3)` with
OpenCV's default seed, checked against the renderer's tiles) tracked with `DICT_3X3_32` and seed
001's `calibration_matrix.npy` + `distortion_coefficients.npy`, against the same frames with
Arena's own `calibration.yaml`, and against a scene of Arena's default `DICT_4X4_1000` markers.

Part `camera_frame`: no floor marker, `world.frame = "camera"`, a camera 2 m up tilted 20° and
rolled 2°: positions against the truth expressed in the frame as it is defined, distances between
robots in each frame against their true distances, yaw; and the locked frame's own origin and
axis errors. Every scene has sensor noise, lens distortion, motion blur and JPEG compression; the
truth is each robot's pose averaged over the frame's exposure (what the blurred frame shows), and
`yaw_deg_vs_instant` compares with the pose at the frame's instant instead.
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
from dataclasses import replace
from itertools import combinations
from pathlib import Path

import cv2
import numpy as np

from arena.config import load_config
from arena.model.geometry import RigidTransform
from arena.sim.overhead.scenario import arena_toml, benchmark_spec, write_scene
from arena.sim.overhead.scene import FloorMarker, SceneRenderer, SceneSpec, marker_tile
from arena.vision.floor import Floor
from arena.vision.processor import FrameProcessor

Truth = dict[tuple[int, str], tuple[float, float, float]]
_EXPOSURE_SAMPLES = 24


def _exposure_mean(spec: SceneSpec, robot: str, t: float) -> tuple[float, float, float]:
    """The robot's pose averaged over the frame's exposure (the renderer's motion blur is centred
    on t): what the frame shows. At a switch from driving to turning on the spot the instant's
    yaw is up to 0.6° off what the blurred image holds."""
    scripted = next(r for r in spec.robots if r.name == robot)
    times = t + spec.exposure_s * (np.arange(_EXPOSURE_SAMPLES) + 0.5) / _EXPOSURE_SAMPLES
    poses = [scripted.pose(float(ti - spec.exposure_s / 2)) for ti in times]
    yaw = math.atan2(sum(math.sin(p.yaw) for p in poses), sum(math.cos(p.yaw) for p in poses))
    return (float(np.mean([p.x for p in poses])), float(np.mean([p.y for p in poses])), yaw)


def _truth(
    path: Path, spec: SceneSpec, to_frame: RigidTransform | None = None, instant: bool = False
) -> Truth:
    """(frame, robot) -> (x, y, yaw) of the visible robots over each frame's exposure (or at its
    `instant`), in the `camera` frame if given."""
    truth: Truth = {}
    with path.open(newline="") as fh:
        for row in csv.DictReader(fh):
            if row["visible"] != "1":
                continue
            x, y, yaw = float(row["x"]), float(row["y"]), float(row["yaw"])
            if not instant:
                x, y, yaw = _exposure_mean(spec, row["robot"], float(row["t"]))
            if to_frame is not None:
                x, y, _ = to_frame.apply(np.array([[x, y, 0.0]]))[0]
                heading = to_frame.rotation @ [math.cos(yaw), math.sin(yaw), 0.0]
                yaw = math.atan2(heading[1], heading[0])
            truth[(int(row["frame"]), row["robot"])] = (float(x), float(y), yaw)
    return truth


def _track(frames: Path, config: Path, out: Path) -> tuple[dict[tuple[int, str], tuple], float]:
    """Run `arena track` as a user would; (frame, robot) -> (x, y, yaw) of camera poses."""
    start = time.perf_counter()
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    subprocess.run(
        [sys.executable, "-m", "arena", "track", str(frames), "--config", str(config), "--out",
         str(out)],
        check=True, capture_output=True, env=env, timeout=3600,
    )  # fmt: skip
    seconds = time.perf_counter() - start
    poses = {}
    for line in out.read_text().splitlines():
        row = json.loads(line)
        if row["source"] == "camera":
            poses[(row["frame"], row["robot"])] = (row["x"], row["y"], row["yaw"])
    return poses, seconds


def _errors(poses: dict, truth: Truth, skip_frames: int) -> dict:
    """Position (mm) and yaw (deg) errors, the share of visible robots located, and the per-frame
    errors of the distances between robots (mm)."""
    position, yaw, gaps = [], [], []
    wanted = {k: v for k, v in truth.items() if k[0] >= skip_frames}
    for key, (tx, ty, tyaw) in wanted.items():
        if key in poses:
            x, y, est_yaw = poses[key]
            position.append(math.hypot(x - tx, y - ty) * 1000)
            yaw.append(abs(math.degrees(math.remainder(est_yaw - tyaw, math.tau))))
    frames = sorted({f for f, _ in wanted})
    for frame in frames:
        robots = sorted(r for f, r in wanted if f == frame and (f, r) in poses)
        for a, b in combinations(robots, 2):
            pa, pb = poses[(frame, a)], poses[(frame, b)]
            ta, tb = truth[(frame, a)], truth[(frame, b)]
            est = math.hypot(pa[0] - pb[0], pa[1] - pb[1])
            true = math.hypot(ta[0] - tb[0], ta[1] - tb[1])
            gaps.append(abs(est - true) * 1000)

    def summary(values: list[float]) -> dict:
        array = np.array(values) if values else np.array([math.nan])
        return {
            "p50": round(float(np.percentile(array, 50)), 3),
            "p95": round(float(np.percentile(array, 95)), 3),
            "max": round(float(array.max()), 3),
        }

    return {
        "located": f"{len(position)}/{len(wanted)}",
        "position_mm": summary(position),
        "yaw_deg": summary(yaw),
        "pair_distance_mm": summary(gaps),
    }


def _seed001_tiles_match(spec: SceneSpec) -> bool:
    """The renderer prints exactly what seed 001's generator printed."""
    seed_book = cv2.aruco.extendDictionary(32, 3)
    for robot in spec.robots:
        tile = marker_tile(spec.dictionary, robot.marker_id, 20, margin_cells=0)
        seed = cv2.aruco.generateImageMarker(seed_book, robot.marker_id, tile.shape[0])
        if not np.array_equal(tile, seed):
            return False
    return True


def dictionary_part(root: Path, frames: int) -> dict:
    """Seed 001's markers and .npy pair against Arena's own files and markers."""
    floor = (FloorMarker(10, 0.0, 0.0, 0.15), FloorMarker(30, 0.0, 0.42, 0.11, 0.4))
    seed_spec = replace(benchmark_spec(), dictionary="DICT_3X3_32", floor_markers=floor)
    seed_scene = write_scene(root / "seed001", seed_spec, frames)
    model = SceneRenderer(seed_spec).model
    np.save(seed_scene.root / "calibration_matrix.npy", model.matrix)
    np.save(seed_scene.root / "distortion_coefficients.npy", model.dist.reshape(1, -1))
    npy_config = seed_scene.root / "arena-npy.toml"
    npy_config.write_text(arena_toml(seed_spec, "calibration_matrix.npy", "frames"))
    own_scene = write_scene(root / "own", benchmark_spec(), frames)
    runs = {
        "seed001_markers_npy_pair": (seed_scene, npy_config),
        "seed001_markers_own_yaml": (seed_scene, seed_scene.config),
        "own_markers_own_yaml": (own_scene, own_scene.config),
    }
    result: dict = {"tiles_are_seed001s": _seed001_tiles_match(seed_spec)}
    specs = {"seed001_markers_npy_pair": seed_spec, "seed001_markers_own_yaml": seed_spec}
    for name, (scene, config) in runs.items():
        poses, seconds = _track(scene.frames, config, scene.root / f"{name}.jsonl")
        truth = _truth(scene.truth_csv, specs.get(name, benchmark_spec()))
        result[name] = {**_errors(poses, truth, 10), "seconds": round(seconds, 1)}
    return result


def camera_frame_part(root: Path, frames: int) -> dict:
    """A tilted camera 2 m up, no floor marker: the `camera` frame from the robots' markers."""
    spec = replace(
        benchmark_spec(), floor_markers=(), tilt_deg=20.0, roll_deg=2.0, look_at=(0.1, 0.05)
    )
    scene = write_scene(root / "camera", spec, frames)  # its arena.toml: world.frame "camera"
    config = scene.config
    sim = spec.world_to_camera()
    truth_frame = Floor.of_world(sim).world_to_camera()
    to_frame = truth_frame.inverse().compose(sim)
    poses, seconds = _track(scene.frames, config, scene.root / "camera.jsonl")
    result = {
        **_errors(poses, _truth(scene.truth_csv, spec, to_frame), 10),
        "seconds": round(seconds, 1),
    }
    instant = _errors(poses, _truth(scene.truth_csv, spec, to_frame, instant=True), 10)
    result["yaw_deg_vs_instant"] = instant["yaw_deg"]
    # The locked frame itself, from the same frames through the processor.
    loaded = load_config(config)
    processor = FrameProcessor(loaded, loaded.cameras[0])
    for n, path in enumerate(sorted(scene.frames.glob("*.jpg"))):
        processor.process_encoded(path.read_bytes(), n / 30, n)
        if processor.world is not None:
            break
    world = processor.world
    assert world is not None, "the camera frame never locked"
    estimate = world.world_to_camera
    cosines = np.clip(np.sum(estimate.rotation * truth_frame.rotation, axis=0), -1.0, 1.0)
    result["frame"] = {
        "frames_used": world.frames_used,
        "reprojection_px": round(world.reprojection_px, 3),
        "origin_error_mm": round(
            float(np.linalg.norm(estimate.translation - truth_frame.translation)) * 1000, 2
        ),
        "axis_error_deg": round(float(np.degrees(np.arccos(cosines)).max()), 3),
        "footprint_m": [round(v, 3) for v in world.footprint_m or ()],
    }
    result["scene"] = {"camera_height_m": 2.0, "tilt_deg": 20.0, "roll_deg": 2.0, "robots": 10}
    return result


def main() -> None:
    """Render (or reuse nothing: always fresh), track, print one JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--out", type=Path, default=None, help="keep the scenes here")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        root = args.out or Path(scratch)
        result = {
            "frames": args.frames,
            "dictionary": dictionary_part(root, args.frames),
            "camera_frame": camera_frame_part(root, args.frames),
            "load_average": [round(v, 2) for v in os.getloadavg()],
        }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
