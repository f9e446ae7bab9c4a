"""Offline speed: `arena track` against the seeds' method, both as whole processes (JSON).

    python -m bench.offline [--frames 200] [--repeats 3] [--out DIR]

Three synthetic 1080p scenes with an origin marker (the seeds' world frame), each a folder of
JPEG frames with noise, lens distortion, motion blur and JPEG compression: `benchmark` (ten
robots, seven driving), and two held-out layouts (`sparse_tilted`: six robots under a higher,
more tilted camera; `dense_low`: ten robots, a lower camera, finer JPEGs). For each scene the two
commands run in turn, A B A B ..., each a fresh process from start-up to its last line written:
`python -m arena track FRAMES --config arena.toml --out poses.jsonl` and
`python -m bench.seed_method FRAMES --config arena.toml --out poses.jsonl` (the seeds' loop:
colour decode, OpenCV's default ArUco detector on the whole frame, one PnP per marker).
`seeds_over_track` is the seeds' wall time over arena track's, pair by pair (median, min, max),
so a change in the machine's speed between pairs falls on both; the CPU seconds (user + sys of
the process and its threads) are printed beside it, which a busy machine inflates less.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from arena.sim.overhead.scenario import WrittenScene, benchmark_robots, benchmark_spec, write_scene
from arena.sim.overhead.scene import SceneSpec

ROOT = Path(__file__).resolve().parent.parent


def scenes() -> dict[str, SceneSpec]:
    """The benchmark scene and two held-out layouts."""
    return {
        "benchmark": benchmark_spec(robots=10, standing=3),
        "sparse_tilted": replace(
            benchmark_spec(),
            robots=benchmark_robots(6, 2, seed=11),
            camera_height_m=2.3,
            tilt_deg=18.0,
            roll_deg=-2.0,
            seed=77,
        ),
        "dense_low": replace(
            benchmark_spec(),
            robots=benchmark_robots(10, 5, seed=23),
            camera_height_m=1.8,
            look_at=(0.1, -0.05),
            jpeg_quality=85,
            noise_sigma=3.0,
            seed=5,
        ),
    }


def _scene(root: Path, spec: SceneSpec, frames: int) -> WrittenScene:
    """The scene written under `root`, reused when it already holds `frames` frames."""
    written = root / "frames"
    if written.is_dir() and len(list(written.glob("*.jpg"))) == frames:
        return WrittenScene(
            root,
            written,
            root / "truth.csv",
            root / "truth.json",
            root / "odometry.csv",
            root / "calibration.yaml",
            root / "arena.toml",
        )
    return write_scene(root, spec, frames)


def _run(command: list[str]) -> tuple[float, float]:
    """Run one command to its end; (wall seconds, CPU seconds of the process and its threads)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, check=True, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _lines(path: Path) -> int:
    """Lines (poses) in a JSON-lines file."""
    with path.open(encoding="utf-8") as fh:
        return sum(1 for _ in fh)


def compare(scene: WrittenScene, frames: int, repeats: int, out: Path) -> dict:
    """Alternate the two whole processes on one scene; wall and CPU figures and their ratios."""
    track = [sys.executable, "-m", "arena", "--log-level", "WARNING", "track", str(scene.frames),
             "--config", str(scene.config), "--out", str(out / "track.jsonl")]  # fmt: skip
    seeds = [sys.executable, "-m", "bench.seed_method", str(scene.frames),
             "--config", str(scene.config), "--out", str(out / "seeds.jsonl")]  # fmt: skip
    _run(track)  # warm-up: the file cache (and numba's, without make setup's kernel build)
    _run(seeds)
    runs: dict[str, list[tuple[float, float]]] = {"track": [], "seeds": []}
    for _ in range(repeats):
        runs["track"].append(_run(track))
        runs["seeds"].append(_run(seeds))

    def side(name: str) -> dict:
        """Median wall and CPU seconds of one command, and its wall ms per frame."""
        walls = [w for w, _ in runs[name]]
        return {
            "wall_s": _spread(walls),
            "cpu_s": _spread([c for _, c in runs[name]]),
            "wall_ms_per_frame": round(1e3 * statistics.median(walls) / frames, 2),
        }

    pairs = list(zip(runs["seeds"], runs["track"], strict=True))
    return {
        "frames": frames,
        "track": {**side("track"), "poses": _lines(out / "track.jsonl")},
        "seeds": {**side("seeds"), "poses": _lines(out / "seeds.jsonl")},
        "seeds_over_track": _spread([s[0] / t[0] for s, t in pairs]),
        "seeds_over_track_cpu": _spread([s[1] / t[1] for s, t in pairs]),
    }


def _spread(values: list[float]) -> dict[str, float]:
    """Median, min and max, rounded."""
    return {
        "median": round(statistics.median(values), 3),
        "min": round(min(values), 3),
        "max": round(max(values), 3),
    }


def main() -> None:
    """Render (or reuse) the scenes, time both methods on each, print one JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200, help="frames per scene")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs of each command")
    parser.add_argument("--out", type=Path, help="keep (and reuse) the rendered scenes here")
    parser.add_argument("--only", nargs="*", choices=sorted(scenes()), help="scenes to run")
    args = parser.parse_args()
    load_at_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        base = args.out or Path(tmp)
        results = {}
        for name, spec in scenes().items():
            if args.only and name not in args.only:
                continue
            scene = _scene(base / name, spec, args.frames)
            results[name] = compare(scene, args.frames, args.repeats, Path(tmp))
    worst = min(r["seeds_over_track"]["median"] for r in results.values())
    print(
        json.dumps(
            {
                "machine": {
                    "cpus": os.cpu_count(),
                    "load_average_1m": [round(load_at_start, 2), round(os.getloadavg()[0], 2)],
                },
                "scenes": results,
                "worst_seeds_over_track": worst,
                "target_seeds_over_track_min": 2.0,
            }
        )
    )


if __name__ == "__main__":
    main()
