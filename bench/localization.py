"""Localization benchmark on synthetic 1080p scenes: accuracy, the seeds' method, throughput (JSON).

    python -m bench.localization [--frames 300] [--robots 10] [--standing 3] [--out DIR]

Renders the issue's benchmark scene (or reuses DIR if it already holds one with the same frame
count), runs the FrameProcessor and the seeds' method (one IPPE_SQUARE solvePnP per marker,
expressed in the origin marker's frame) over the same JPEG files and prints one JSON object.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from arena.config import ArenaConfig, load_config
from arena.model.geometry import RigidTransform, rotation_angle_between
from arena.sim.overhead.scenario import benchmark_spec, write_scene
from arena.vision.camera_model import CameraModel
from arena.vision.processor import FULL_SEARCH_EVERY, FrameProcessor
from bench.seed_method import SeedArena, SeedMethod

Truth = dict[tuple[int, str], tuple[float, float, float, bool]]
Estimates = dict[tuple[int, str], tuple[float, float, float]]


def load_truth(path: Path) -> Truth:
    """(frame, robot) -> (x, y, yaw, visible) from truth.csv."""
    with path.open(newline="") as fh:
        return {
            (int(r["frame"]), r["robot"]): (
                float(r["x"]),
                float(r["y"]),
                float(r["yaw"]),
                r["visible"] == "1",
            )
            for r in csv.DictReader(fh)
        }


class OurMethod:
    """Our FrameProcessor over JPEG files, with its estimates and counters."""

    def __init__(self, config: ArenaConfig, **options: object) -> None:
        """One processor per run (it keeps the world lock between frames)."""
        self.proc = FrameProcessor(config, config.cameras[0], **options)
        self.estimates: Estimates = {}
        self.lock_frame: int | None = None
        self.most_ignored = 0
        self.seconds = 0.0
        self.seconds_after_lock = 0.0

    def step(self, n: int, path: Path) -> None:
        """Read, decode and process one frame."""
        start = time.perf_counter()
        result = self.proc.process_encoded(path.read_bytes(), n / 30, n)
        elapsed = time.perf_counter() - start
        self.seconds += elapsed
        if self.lock_frame is not None:
            self.seconds_after_lock += elapsed
        elif result.origin_locked:
            self.lock_frame = n
        for pose in result.poses:
            self.estimates[(n, pose.robot)] = (pose.pose.x, pose.pose.y, pose.pose.yaw)
        self.most_ignored = max(self.most_ignored, result.ignored_ids)

    def stats(self, frames: int) -> dict[str, float | int]:
        """Throughput and counters."""
        after = frames - (self.lock_frame if self.lock_frame is not None else frames) - 1
        return {
            "lock_frame": -1 if self.lock_frame is None else self.lock_frame,
            "fps_including_lock": frames / self.seconds,
            "fps_after_lock": after / self.seconds_after_lock if after > 0 else 0.0,
            # The scene has exactly one unconfigured marker; more would be misread ids.
            "max_ignored_ids_in_a_frame": self.most_ignored,
        }


def decode_variants(files: list[Path]) -> dict[str, float]:
    """Mean ms per frame of the ways to get the half-size search image and the full frame."""
    blobs = [np.frombuffer(p.read_bytes(), np.uint8) for p in files[:60]]

    def timed(fn) -> float:
        """Mean ms of fn over the blobs."""
        start = time.perf_counter()
        for blob in blobs:
            fn(blob)
        return 1e3 * (time.perf_counter() - start) / len(blobs)

    def full_then_resize(blob: np.ndarray) -> None:
        """What FrameProcessor does: one full decode, a 2x box filter for the search."""
        full = cv2.imdecode(blob, cv2.IMREAD_GRAYSCALE)
        cv2.resize(full, (full.shape[1] // 2, full.shape[0] // 2), interpolation=cv2.INTER_AREA)

    return {
        "gray_full_plus_area_resize_ms": timed(full_then_resize),
        "reduced_2_plus_gray_full_ms": timed(
            lambda b: (
                cv2.imdecode(b, cv2.IMREAD_REDUCED_GRAYSCALE_2),
                cv2.imdecode(b, cv2.IMREAD_GRAYSCALE),
            )
        ),
        "reduced_2_only_ms": timed(lambda b: cv2.imdecode(b, cv2.IMREAD_REDUCED_GRAYSCALE_2)),
        "colour_full_plus_cvtcolor_ms": timed(
            lambda b: cv2.cvtColor(cv2.imdecode(b, cv2.IMREAD_COLOR), cv2.COLOR_BGR2GRAY)
        ),
    }


def accuracy(
    estimates: Estimates, truth: Truth, standing: list[str], first_frame: int
) -> dict[str, float | int]:
    """RMSE, standing-robot jitter, located fraction and gross errors against the truth."""
    errors, jitter = [], {name: [] for name in standing}
    visible = located = gross = 0
    for (frame, robot), (x, y, yaw, seen) in truth.items():
        if frame < first_frame:
            continue
        visible += seen
        est = estimates.get((frame, robot))
        if est is None:
            continue
        located += seen
        err = (est[0] - x, est[1] - y, math.remainder(est[2] - yaw, math.tau))
        if math.hypot(err[0], err[1]) > 0.05:
            gross += 1  # a pose 5 cm off is a wrong identification, not noise
            continue
        errors.append(err)
        if robot in jitter:
            jitter[robot].append(est)
    e = np.array(errors)
    std_xy = [float(np.max(np.std(np.array(v)[:, :2], axis=0))) for v in jitter.values() if v]
    std_yaw = [float(np.std(np.unwrap(np.array(v)[:, 2]))) for v in jitter.values() if v]
    return {
        "poses": len(errors),
        "position_rmse_mm": 1e3 * float(np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2))),
        "position_max_mm": 1e3 * float(np.max(np.hypot(e[:, 0], e[:, 1]))),
        "yaw_rmse_deg": math.degrees(float(np.sqrt(np.mean(e[:, 2] ** 2)))),
        "yaw_max_deg": math.degrees(float(np.max(np.abs(e[:, 2])))),
        "standing_jitter_mm": 1e3 * max(std_xy) if std_xy else None,
        "standing_jitter_deg": math.degrees(max(std_yaw)) if std_yaw else None,
        "located_fraction": located / visible if visible else None,
        "gross_errors": gross,
    }


def command_throughput(
    root: Path, files: list[Path], config: ArenaConfig, model: CameraModel, repeats: int = 2
) -> dict[str, float]:
    """Whole-folder runs: `arena track` (in this process) against the seeds' loop, alternated.

    Each side reads every JPEG of the folder and writes one JSON line per pose; the best of
    `repeats` runs counts for each, so a burst of load from elsewhere does not decide the ratio.
    """
    from arena.__main__ import main as arena_main

    out = root / "bench-track.jsonl"
    ours, seeds = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        code = arena_main(["track", str(root / "frames"), "--config", str(root / "arena.toml"),
                           "--out", str(out)])  # fmt: skip
        ours.append(time.perf_counter() - start)
        if code != 0:
            raise SystemExit(f"arena track failed with exit code {code}")
        start = time.perf_counter()
        seed = SeedMethod(SeedArena.from_config(config, model))
        for n, path in enumerate(files):
            seed.step(n, path)
        with out.open("w", encoding="utf-8") as fh:
            for (n, robot), (x, y, yaw) in sorted(seed.estimates.items()):
                fh.write(
                    json.dumps({"frame": n, "robot": robot, "x": x, "y": y, "yaw": yaw}) + "\n"
                )
        seeds.append(time.perf_counter() - start)
    return {
        "arena_track_fps": len(files) / min(ours),
        "seed_method_fps": len(files) / min(seeds),
        "arena_track_over_seed": min(seeds) / min(ours),
        "runs_each": repeats,
    }


def main() -> None:
    """Run everything and print the JSON report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--robots", type=int, default=10)
    parser.add_argument("--standing", type=int, default=3)
    parser.add_argument("--noise", type=float, default=5.0, help="sensor noise sigma (grey levels)")
    parser.add_argument("--jpeg-quality", type=int, default=70)
    parser.add_argument("--out", type=Path, default=None, help="scene folder (kept)")
    args = parser.parse_args()
    root = args.out or Path(tempfile.mkdtemp(prefix="arena-bench-"))
    spec = benchmark_spec(
        args.robots, args.standing, noise_sigma=args.noise, jpeg_quality=args.jpeg_quality
    )
    frames_dir = root / "frames"
    render_s = 0.0
    if not frames_dir.is_dir() or len(list(frames_dir.glob("*.jpg"))) != args.frames:
        start = time.perf_counter()
        write_scene(root, spec, args.frames)
        render_s = time.perf_counter() - start
    config = load_config(root / "arena.toml")
    model = CameraModel.load(root / "calibration.yaml")
    files = sorted(frames_dir.glob("*.jpg"))
    truth = load_truth(root / "truth.csv")
    standing = [r.name for r in spec.robots[: args.standing]]

    # Interleaved frame by frame, so that load from other processes hits every method alike.
    # ours: every frame searched whole; regions: the default, a whole-frame search every
    # FULL_SEARCH_EVERY frames and only the regions around known markers in between.
    ours, regions = OurMethod(config, full_search_every=1), OurMethod(config)
    seed = SeedMethod(SeedArena.from_config(config, model))
    for n, path in enumerate(files):
        ours.step(n, path)
        regions.step(n, path)
        seed.step(n, path)
    ours_stats, rois_stats = ours.stats(len(files)), regions.stats(len(files))
    seed_stats = {"fps": len(files) / seed.seconds}
    first = max(ours_stats["lock_frame"], 0) + 1  # compare on the same frames
    mine = accuracy(ours.estimates, truth, standing, first)
    theirs = accuracy(seed.estimates, truth, standing, first)
    world = ours.proc.world
    extrinsics = json.loads((root / "truth.json").read_text())["extrinsics"]
    true_cam = RigidTransform.from_rvec_tvec(
        np.array(extrinsics["rvec"]), np.array(extrinsics["tvec"])
    )
    report = {
        "scene": {
            "frames": args.frames,
            "robots": args.robots,
            "standing": args.standing,
            "size": f"{spec.width}x{spec.height}",
            "noise_sigma": spec.noise_sigma,
            "jpeg_quality": spec.jpeg_quality,
            "blur_speed_m_s": 0.3,
            "render_s": round(render_s, 1),
            "folder": str(root),
        },
        "world_frame": None
        if world is None
        else {
            "rotation_error_deg": math.degrees(
                rotation_angle_between(world.world_to_camera.rotation, true_cam.rotation)
            ),
            "camera_position_error_mm": 1e3
            * float(np.linalg.norm(world.camera_position - true_cam.inverse().translation)),
            "frames_used": world.frames_used,
            "reprojection_px": world.reprojection_px,
        },
        "ours": {"full_search_every": 1, **mine, **ours_stats},
        "ours_region_search": {
            "full_search_every": FULL_SEARCH_EVERY,
            **accuracy(regions.estimates, truth, standing, first),
            **rois_stats,
        },
        "seed_method": {**theirs, **seed_stats},
        "decode": decode_variants(files),
        "track_command": command_throughput(root, files, config, model),
        "ratios": {
            "position_rmse_ours_over_seed": mine["position_rmse_mm"] / theirs["position_rmse_mm"],
            "yaw_rmse_ours_over_seed": mine["yaw_rmse_deg"] / theirs["yaw_rmse_deg"],
            "throughput_ours_over_seed": ours_stats["fps_including_lock"] / seed_stats["fps"],
            "throughput_region_search_over_seed": rois_stats["fps_including_lock"]
            / seed_stats["fps"],
        },
    }
    print(json.dumps(report, default=float))


if __name__ == "__main__":
    main()
