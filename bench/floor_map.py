"""Floor-marker map benchmark: one 1080p camera over the origin marker and four map markers (JSON).

    python -m bench.floor_map [--frames 40] [--noise 5] [--jpeg-quality 70] [--map-frames 15]

Renders the benchmark camera (2 m up, tilted 10°, barrel distortion, uneven light, noise, JPEG)
over origin marker 10 and four unmeasured 15 cm floor markers near the corners of its view, with
standing robots on a grid over the whole view. In one run, on the same frames: the origin alone
(today's lock), and the map (the markers mapped from the first `--map-frames` frames by the
bundle adjustment, then the camera locked again by all five markers). Prints the robots'
position and yaw RMSE over the whole arena and by distance from the origin, the map markers'
errors and the time the adjustment took; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.optimize  # noqa: F401  # loaded ahead: adjustment_ms is the adjustment, not the import

from arena.config import ArenaConfig, load_config
from arena.model.geometry import rotation_angle_between
from arena.sim.overhead.scenario import MAP_MARKERS, mapped_spec, mapped_toml
from arena.sim.overhead.scene import SceneRenderer, SceneSpec
from arena.vision.floor_map import FloorMap, build_map
from arena.vision.floor_map_file import frame_key
from arena.vision.processor import FrameProcessor, FrameResult
from arena.vision.world import floor_marker_layout

LOCK_FRAMES = 10
BANDS_M = (0.6, 1.1)  # distance bands from the origin: <0.6, 0.6..1.1, >=1.1


def configs(root: Path, spec: SceneSpec) -> tuple[ArenaConfig, ArenaConfig]:
    """The arena with the map markers, and the same arena without them (origin alone)."""
    spec.camera_model().save(root / "calibration.yaml")
    (root / "frames").mkdir(exist_ok=True)
    ids = tuple(m.marker_id for m in MAP_MARKERS)
    (root / "mapped.toml").write_text(mapped_toml(spec, ids, str(root / "data")), "utf-8")
    (root / "origin.toml").write_text(mapped_toml(spec, (), str(root / "data")), "utf-8")
    return load_config(root / "mapped.toml"), load_config(root / "origin.toml")


def errors(results: list[FrameResult], spec: SceneSpec) -> dict[str, object]:
    """Position and yaw RMSE of every pose against the standing robots' truth, by band."""
    truth = {r.name: r.start for r in spec.robots}
    rows = []
    for result in results:
        for pose in result.poses:
            t = truth[pose.robot]
            rows.append(
                (
                    math.hypot(t.x, t.y),
                    math.hypot(pose.pose.x - t.x, pose.pose.y - t.y),
                    math.remainder(pose.pose.yaw - t.yaw, math.tau),
                )
            )
    table = np.array(rows)

    def rmse_mm(mask: np.ndarray) -> float | None:
        if not np.any(mask):
            return None
        return round(1e3 * float(np.sqrt(np.mean(table[mask, 1] ** 2))), 3)

    distance = table[:, 0]
    low, high = BANDS_M
    return {
        "poses": len(rows),
        "position_rmse_mm": rmse_mm(np.ones(len(rows), bool)),
        "position_max_mm": round(1e3 * float(np.max(table[:, 1])), 3),
        "yaw_rmse_deg": round(math.degrees(float(np.sqrt(np.mean(table[:, 2] ** 2)))), 4),
        f"rmse_mm_within_{low}_m": rmse_mm(distance < low),
        f"rmse_mm_{low}_to_{high}_m": rmse_mm((distance >= low) & (distance < high)),
        f"rmse_mm_beyond_{high}_m": rmse_mm(distance >= high),
    }


def camera_errors(proc: FrameProcessor, spec: SceneSpec) -> dict[str, float | list[int]]:
    world = proc.world
    assert world is not None
    truth = spec.world_to_camera()
    return {
        "markers": list(world.markers),
        "camera_position_error_mm": round(
            1e3 * float(np.linalg.norm(world.camera_position - truth.inverse().translation)), 3
        ),
        "rotation_error_deg": round(
            math.degrees(rotation_angle_between(world.world_to_camera.rotation, truth.rotation)),
            4,
        ),
        "reprojection_px": round(world.reprojection_px, 3),
    }


def map_errors(floor_map: FloorMap) -> dict[str, float]:
    worst_mm, worst_deg = 0.0, 0.0
    for truth in MAP_MARKERS:
        mapped = floor_map.marker(truth.marker_id)
        assert mapped is not None, truth
        worst_mm = max(worst_mm, 1e3 * math.hypot(mapped.x - truth.x, mapped.y - truth.y))
        worst_deg = max(
            worst_deg, abs(math.degrees(math.remainder(mapped.yaw - truth.yaw, math.tau)))
        )
    return {
        "markers": len(floor_map.markers),
        "max_position_error_mm": round(worst_mm, 3),
        "max_yaw_error_deg": round(worst_deg, 4),
        "residual_rms_px": round(floor_map.residual_px, 4),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--map-frames", type=int, default=15)
    parser.add_argument("--noise", type=float, default=5.0, help="sensor noise sigma (grey levels)")
    parser.add_argument("--jpeg-quality", type=int, default=70)
    args = parser.parse_args()
    spec = mapped_spec(noise_sigma=args.noise, jpeg_quality=args.jpeg_quality)
    start = time.perf_counter()
    renderer = SceneRenderer(spec)
    frames = [renderer.encode(renderer.render(n / 30)) for n in range(args.frames)]
    render_s = time.perf_counter() - start
    measured = args.map_frames + LOCK_FRAMES  # both measured on the frames after these
    if measured >= args.frames:
        raise SystemExit(f"--frames must exceed --map-frames + {LOCK_FRAMES}")
    with tempfile.TemporaryDirectory(prefix="arena-bench-map-") as tmp:
        mapped_config, origin_config = configs(Path(tmp), spec)
        alone = FrameProcessor(origin_config, origin_config.cameras[0], lock_frames=LOCK_FRAMES)
        mapped = FrameProcessor(mapped_config, mapped_config.cameras[0], lock_frames=LOCK_FRAMES)
        world = mapped_config.world
        assert world.map_marker_size_m is not None
        alone_results, mapped_results = [], []
        capture = mapped.start_mapping(args.map_frames)
        adjust_s = 0.0
        floor_map = None
        for n, data in enumerate(frames):
            result = alone.process_encoded(data, n / 30, n)
            if n >= measured:
                alone_results.append(result)
            result = mapped.process_encoded(data, n / 30, n)
            if n >= measured:
                mapped_results.append(result)
            if floor_map is None and capture.done():
                began = time.perf_counter()
                floor_map = build_map(
                    [capture.result()],
                    floor_marker_layout(world),
                    world.map_markers,
                    world.map_marker_size_m,
                    frame_key(world),
                    time.time(),
                )
                adjust_s = time.perf_counter() - began
                mapped.set_floor_map(floor_map)
        assert floor_map is not None
        report = {
            "bench": "floor_map",
            "scene": {
                "size": f"{spec.width}x{spec.height}",
                "frames": args.frames,
                "map_frames": args.map_frames,
                "measured_frames": args.frames - measured,
                "robots_standing": len(spec.robots),
                "noise_sigma": spec.noise_sigma,
                "jpeg_quality": spec.jpeg_quality,
                "map_markers": [{"id": m.marker_id, "x": m.x, "y": m.y} for m in MAP_MARKERS],
                "render_s": round(render_s, 1),
            },
            "origin_alone": {**errors(alone_results, spec), "camera": camera_errors(alone, spec)},
            "with_map": {**errors(mapped_results, spec), "camera": camera_errors(mapped, spec)},
            "map": {**map_errors(floor_map), "adjustment_ms": round(1e3 * adjust_s, 1)},
            "target_position_rmse_mm": 0.5,
            "load_average": [round(v, 1) for v in os.getloadavg()],
        }
    print(json.dumps(report))


if __name__ == "__main__":
    main()
