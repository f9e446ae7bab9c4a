"""Ready-made scenes (the benchmark layout) and writing a scene to disk with truth and odometry."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from arena.model.types import Pose2D
from arena.sim.overhead.scene import (
    DriveSegment,
    FloorMarker,
    SceneRenderer,
    SceneSpec,
    ScriptedRobot,
)

ROBOT_FIRST_ID = 11
DISTRACTOR_ID = 77


def benchmark_robots(
    count: int = 10, standing: int = 3, seed: int = 7
) -> tuple[ScriptedRobot, ...]:
    """`count` robots in a 4x3 grid of cells around the origin marker; the first `standing`
    stand still, the others patrol their cell at 0.3 m/s and turn on the spot."""
    rng = np.random.default_rng(seed)
    cells = [(cx, cy) for cy in (-0.45, 0.0, 0.45) for cx in (-0.9, -0.3, 0.3, 0.9)]
    cells.remove((-0.3, 0.0))  # the origin marker's cell
    cells.remove((0.3, 0.0))  # keep the middle free around it
    cells += [(-0.3, 0.0), (0.3, 0.0)]
    robots = []
    for i in range(count):
        cx, cy = cells[i % len(cells)]
        yaw = float(rng.uniform(-math.pi, math.pi))
        if i < standing:
            start = Pose2D(cx + float(rng.uniform(-0.05, 0.05)), cy, yaw)
            robots.append(ScriptedRobot(f"r{i + 1}", ROBOT_FIRST_ID + i, start))
            continue
        # Patrol along x: 0.3 m/s for 0.8 s (24 cm), then a half turn in 1.2 s, and back.
        speed = 0.3
        start = Pose2D(cx - 0.12, cy + float(rng.uniform(-0.03, 0.03)), 0.0)
        turn = math.pi / 1.2 * (1 if i % 2 else -1)
        schedule = (
            DriveSegment(0.8, speed, 0.0),
            DriveSegment(1.2, 0.0, turn),
            DriveSegment(0.8, speed, 0.0),
            DriveSegment(1.2, 0.0, -turn),
        )
        robots.append(ScriptedRobot(f"r{i + 1}", ROBOT_FIRST_ID + i, start, schedule))
    return tuple(robots)


def benchmark_spec(robots: int = 10, standing: int = 3, **changes: Any) -> SceneSpec:
    """The issue's benchmark scene: origin marker 10, one unconfigured distractor on the floor."""
    floor = (FloorMarker(10, 0.0, 0.0, 0.15), FloorMarker(DISTRACTOR_ID, 0.0, 0.42, 0.11, 0.4))
    spec = SceneSpec(floor_markers=floor, robots=benchmark_robots(robots, standing))
    return replace(spec, **changes) if changes else spec


@dataclass(frozen=True)
class WrittenScene:
    """Paths of a scene written to disk."""

    root: Path
    frames: Path
    truth_csv: Path
    truth_json: Path
    odometry_csv: Path
    calibration: Path
    config: Path


def arena_toml(
    spec: SceneSpec,
    calibration: str,
    source: str,
    robot_cameras: Mapping[str, str] | None = None,
    frame: str = "origin_marker",
    world_keys: str = "",
) -> str:
    """An arena.toml for the scene (world from its first floor marker, or with `frame` "camera"
    the camera's own; every robot configured; `robot_cameras`: the own camera URL of some;
    `world_keys`: more lines of [world])."""
    own = robot_cameras or {}
    lines = ["[markers]", f'dictionary = "{spec.dictionary}"', "", "[world]", f'frame = "{frame}"']
    if frame == "origin_marker":
        origin = spec.floor_markers[0]
        lines += [f"origin_marker = {origin.marker_id}", f"origin_marker_size_m = {origin.size_m}"]
    if world_keys:
        lines.append(world_keys.strip())
    lines += [
        "",
        "[[cameras]]",
        'name = "top"',
        f'source = "{source}"',
        f'calibration = "{calibration}"',
        "",
    ]
    for r in spec.robots:
        lines += [
            "[[robots]]",
            f'name = "{r.name}"',
            f"marker_id = {r.marker_id}",
            f"marker_size_m = {r.marker_size_m}",
            f"marker_height_m = {r.marker_height_m}",
            f"wheel_radius_m = {r.wheel_radius_m}",
            f"wheel_distance_m = {r.wheel_distance_m}",
            *([f'camera = "{own[r.name]}"'] if r.name in own else []),
            "",
        ]
    return "\n".join(lines)


def write_scene(
    root: Path,
    spec: SceneSpec,
    frames: int,
    fps: float = 30.0,
    odometry_hz: float = 20.0,
    renderer: SceneRenderer | None = None,
) -> WrittenScene:
    """Render `frames` frames to root/frames/NNNNNN.jpg with truth, odometry, calibration, config."""
    root = Path(root)
    frame_dir = root / "frames"
    frame_dir.mkdir(parents=True, exist_ok=True)
    renderer = renderer or SceneRenderer(spec)
    paths = WrittenScene(
        root,
        frame_dir,
        root / "truth.csv",
        root / "truth.json",
        root / "odometry.csv",
        root / "calibration.yaml",
        root / "arena.toml",
    )
    renderer.model.save(paths.calibration)
    # A scene without floor markers is tracked in the camera's own frame.
    frame = "origin_marker" if spec.floor_markers else "camera"
    config = arena_toml(spec, "calibration.yaml", "frames", frame=frame)
    paths.config.write_text(config, encoding="utf-8")
    truth = []
    with paths.truth_csv.open("w", newline="", encoding="utf-8") as fh:
        out = csv.writer(fh)
        out.writerow(["frame", "t", "robot", "marker_id", "x", "y", "yaw", "visible"])
        for n in range(frames):
            t = n / fps
            (frame_dir / f"{n:06d}.jpg").write_bytes(renderer.encode(renderer.render(t)))
            for robot in spec.robots:
                pose = robot.pose(t)
                visible = renderer.visible(robot, pose)
                out.writerow(
                    [
                        n,
                        f"{t:.6f}",
                        robot.name,
                        robot.marker_id,
                        f"{pose.x:.6f}",
                        f"{pose.y:.6f}",
                        f"{pose.yaw:.6f}",
                        int(visible),
                    ]
                )
                truth.append(
                    {
                        "frame": n,
                        "t": t,
                        "robot": robot.name,
                        "x": pose.x,
                        "y": pose.y,
                        "yaw": pose.yaw,
                        "visible": visible,
                    }
                )
    rvec, tvec = renderer.extrinsics.rvec_tvec()
    paths.truth_json.write_text(
        json.dumps(
            {
                "fps": fps,
                "frames": frames,
                "spec": _spec_json(spec),
                "extrinsics": {"rvec": rvec.tolist(), "tvec": tvec.tolist()},
                "poses": truth,
            }
        ),
        encoding="utf-8",
    )
    write_odometry(paths.odometry_csv, spec, frames / fps, odometry_hz)
    return paths


def write_odometry(path: Path, spec: SceneSpec, duration: float, hz: float) -> None:
    """Wheel speeds of every robot at `hz` (t on the frame clock), `t,robot,omega_left,omega_right`."""
    with path.open("w", newline="", encoding="utf-8") as fh:
        out = csv.writer(fh)
        out.writerow(["t", "robot", "omega_left", "omega_right"])
        for k in range(int(duration * hz) + 1):
            t = k / hz
            for robot in spec.robots:
                left, right = robot.wheel_speeds(t)
                out.writerow([f"{t:.6f}", robot.name, f"{left:.6f}", f"{right:.6f}"])


def _spec_json(spec: SceneSpec) -> dict:
    data = asdict(spec)
    data["dist"] = list(spec.dist)
    return data


MAP_FIRST_ID = 40
# Four map markers near the corners of the benchmark camera's view, clear of the robots' cells.
MAP_MARKERS = (
    FloorMarker(MAP_FIRST_ID, -1.15, 0.6, 0.15, 0.3),
    FloorMarker(MAP_FIRST_ID + 1, 1.15, 0.6, 0.15, -0.5),
    FloorMarker(MAP_FIRST_ID + 2, 1.12, -0.7, 0.15, 2.0),
    FloorMarker(MAP_FIRST_ID + 3, -1.12, -0.7, 0.15, -2.4),
)


def standing_grid(columns: int = 4, rows: int = 3) -> tuple[ScriptedRobot, ...]:
    """Standing robots on a grid over the benchmark camera's view (x -0.9..0.9, y -0.45..0.45),
    none on the origin marker, each at its own angle."""
    rng = np.random.default_rng(11)
    robots: list[ScriptedRobot] = []
    for y in np.linspace(-0.45, 0.45, rows):
        for x in np.linspace(-0.9, 0.9, columns):
            if abs(x) < 0.2 and abs(y) < 0.2:
                continue
            n = len(robots)
            yaw = float(rng.uniform(-math.pi, math.pi))
            pose = Pose2D(float(x), float(y), yaw)
            robots.append(ScriptedRobot(f"r{n + 1}", ROBOT_FIRST_ID + n, pose))
    return tuple(robots)


def mapped_spec(map_markers: tuple[FloorMarker, ...] = MAP_MARKERS, **changes: Any) -> SceneSpec:
    """The benchmark camera over origin marker 10 and `map_markers`, with standing robots."""
    floor = (FloorMarker(10, 0.0, 0.0, 0.15), *map_markers)
    spec = SceneSpec(floor_markers=floor, robots=standing_grid())
    return replace(spec, **changes) if changes else spec


def map_keys(map_ids: tuple[int, ...], size_m: float = 0.15) -> str:
    """The [world] lines of a floor-marker map."""
    return f"map_markers = {list(map_ids)}\nmap_marker_size_m = {size_m}"


def mapped_toml(spec: SceneSpec, map_ids: tuple[int, ...], data_dir: str) -> str:
    """An arena.toml for a mapped scene (camera "top" from an image folder "frames")."""
    size = spec.floor_markers[0].size_m
    base = arena_toml(spec, "calibration.yaml", "frames", world_keys=map_keys(map_ids, size))
    return base + f'\n[server]\ndata_dir = "{data_dir}"\n'
