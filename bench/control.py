"""Benchmark: path following in the simulator, our controller beside the seed's steering; prints JSON.

Simulated differential-drive robots (wheel noise, slip, unequal wheels) see camera poses 60 ms late
and act on commands 50 ms late, at 0.15 m/s; one seeded run per path. Then two robots draw one
picture together and the closest they came is reported beside the safety distance.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from arena.model.barrier import make_unicycle_barrier  # noqa: E402
from arena.model.drawing import Paper, clip, plan_jobs, share  # noqa: E402
from arena.model.paths import polyline  # noqa: E402
from arena.model.pursuit import Limits, make_pure_pursuit  # noqa: E402
from arena.model.seed_steering import make_seed_steering  # noqa: E402
from arena.model.types import Pose2D  # noqa: E402
from arena.sim.motion.follow import (  # noqa: E402
    PlanDriver,
    PursuitDriver,
    SeedDriver,
    SimSettings,
    cross_track,
    simulate,
)
from arena.sim.motion.shapes import PATHS, picture, start_pose  # noqa: E402

SAFETY_DISTANCE_M = 0.2
RESERVE_MARGIN_M = 0.05


def run_paths(seed: int) -> dict[str, dict[str, object]]:
    """Each path driven by ours and by the seed's steering: cross-track RMS and max."""
    settings = SimSettings()
    limits = Limits(speed=0.15)
    out: dict[str, dict[str, object]] = {}
    for name, make in PATHS.items():
        points = make()
        start = start_pose(points)
        ours = PursuitDriver(make_pure_pursuit(limits), points, settings.latency, limits)
        seed_driver = SeedDriver(make_seed_steering(speed=limits.speed), points)
        row: dict[str, object] = {"length_m": round(polyline(points).length, 3)}
        for key, driver in (("ours", ours), ("seed", seed_driver)):
            trace = simulate([driver], [start], settings, seed)[0]
            rms, top = cross_track(points, trace.poses[::5])
            row[key] = {
                "rms_m": round(rms, 5),
                "max_m": round(top, 5),
                "finished": trace.finished_at is not None,
                "time_s": round(trace.finished_at or trace.t[-1], 2),
            }
        ours_rms = row["ours"]["rms_m"]  # type: ignore[index]
        seed_rms = row["seed"]["rms_m"]  # type: ignore[index]
        row["ratio_ours_to_seed_rms"] = round(ours_rms / seed_rms, 3) if seed_rms else None
        out[name] = row
    return out


def run_drawing(seed: int) -> dict[str, object]:
    """Two robots draw one picture: strokes shared out, paths reserved, barrier certificate."""
    settings = SimSettings(max_time_s=240.0)
    limits = Limits(speed=0.15)
    strokes, _ = clip(picture(), Paper(0.3, 0.3, 1.3, 1.0))
    starts = [Pose2D(0.2, 0.2, math.pi / 2), Pose2D(1.4, 0.2, math.pi / 2)]
    shares = share(strokes, [(p.x, p.y) for p in starts])
    floor: list[PlanDriver] = []
    for indices, start in zip(shares, starts, strict=True):
        jobs = plan_jobs(strokes, indices, (start.x, start.y))
        floor.append(
            PlanDriver(
                make_pure_pursuit(limits),
                jobs,
                settings.latency,
                limits,
                floor,
                SAFETY_DISTANCE_M + RESERVE_MARGIN_M,
            )
        )
    closest = [math.inf]

    def watch(_t: float, poses: list[Pose2D]) -> None:
        """Keep the smallest centre distance seen."""
        closest[0] = min(closest[0], math.dist((poses[0].x, poses[0].y), (poses[1].x, poses[1].y)))

    barrier = make_unicycle_barrier(SAFETY_DISTANCE_M)
    traces = simulate(floor, starts, settings, seed, certificate=barrier, on_tick=watch)
    lines = [polyline(s) for s in strokes]
    drawn = [
        min(line.distance(p.x, p.y) for line in lines)
        for trace in traces
        for p, pen in list(zip(trace.poses, trace.pens, strict=True))[::10]
        if pen
    ]
    return {
        "min_robot_distance_m": round(closest[0], 4),
        "strokes": len(strokes),
        "strokes_per_robot": [len(s) for s in shares],
        "finished": all(t.finished_at is not None for t in traces),
        "time_s": round(max(t.finished_at or t.t[-1] for t in traces), 2),
        "waited_s": [round(d.waited_s, 2) for d in floor],
        "pen_down_rms_m": round(math.sqrt(sum(e * e for e in drawn) / len(drawn)), 5),
        "pen_down_max_m": round(max(drawn), 5),
    }


def main() -> int:
    """Run both parts and print one JSON object on the last line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    wall = time.perf_counter()
    paths = run_paths(args.seed)
    drawing = run_drawing(args.seed)
    settings = SimSettings()
    result = {
        "paths": paths,
        "min_robot_distance_m": drawing.pop("min_robot_distance_m"),
        "safety_distance_m": SAFETY_DISTANCE_M,
        "drawing": drawing,
        "speed_m_s": 0.15,
        "pose_latency_s": settings.latency.pose_s,
        "command_latency_s": settings.latency.command_s,
        "seed": args.seed,
        "targets": {"rms_m": 0.01, "max_m": 0.03, "ratio_ours_to_seed_rms": 1 / 3},
        "wall_s": round(time.perf_counter() - wall, 2),
    }
    print(json.dumps(result, separators=(",", ":")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
