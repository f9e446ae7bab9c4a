"""The demo's arena as data: bounds, obstacles, robots' start poses, and the arena.toml for it.

One overhead camera ~2 m above the origin marker (the synthetic scene's camera), a 2 m x 1.1 m
playing field around it with three virtual obstacles, and up to ten robots with markers 11..20,
each with its own first-person camera. With two overhead cameras (`arena demo --cameras 2`) they
hang side by side above x = -0.8 and x = +0.8 m, overlapping by about 0.9 m around the origin
marker, over a 3.1 m x 1.1 m field. Everything the server reads is written by code here.
"""

from __future__ import annotations

import math
import secrets
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from arena.model.types import Pose2D
from arena.sim.fpv.camera import write_calibration
from arena.sim.fpv.world import DEFAULT_LATENCY_S
from arena.sim.overhead.multi import side_by_side
from arena.sim.overhead.scene import FloorMarker, SceneSpec

MAX_ROBOTS = 10
FIRST_MARKER = 11
BOUNDS = (-1.0, -0.55, 1.0, 0.55)
MAX_CAMERAS = 2
WIDE_BOUNDS = (-1.55, -0.55, 1.55, 0.55)  # two cameras' field
OBSTACLES = (
    ("box", (-0.55, 0.25), "[0.2, 0.1]"),
    ("cylinder", (0.55, -0.2), "0.15"),
    ("box", (0.6, 0.3), "[0.1, 0.2]"),
)
# A headless demo's bot games (its test, the soak) must end by themselves within a minute whatever
# the bots' luck: one life, hard, a slower gun so that zombies gather, and a short pause between
# rounds. A person playing gets the defaults.
QUICK_GAME_LINES = (
    "lives = 1",
    'difficulty = "hard"',
    "countdown_s = 2",
    "round_pause_s = 1",
    "fire_cooldown_s = 0.8",
)
# Start poses in two rows facing the middle, clear of the obstacles and the origin marker.
STARTS = tuple(
    Pose2D(x, y, yaw)
    for y, yaw in ((-0.4, math.pi / 2), (0.4, -math.pi / 2))
    for x in (-0.8, -0.3, 0.1, 0.35, 0.85)
)
ROBOT = {
    "marker_size_m": 0.11,
    "marker_height_m": 0.10,
    "wheel_radius_m": 0.0275,
    "wheel_distance_m": 0.114,
    "max_wheel_speed_rad_s": 12.0,
}


@dataclass(frozen=True)
class DemoRobot:
    """One simulated robot: name, marker, start pose, token and its camera's base URL."""

    name: str
    marker_id: int
    start: Pose2D
    token: str
    camera_url: str


def demo_robots(count: int, camera_urls: list[str]) -> tuple[DemoRobot, ...]:
    """`count` robots named robot1.. with fresh tokens, one camera URL each."""
    if not 1 <= count <= MAX_ROBOTS:
        raise ValueError(f"the demo runs 1..{MAX_ROBOTS} robots, not {count}")
    return tuple(
        DemoRobot(
            f"robot{i + 1}",
            FIRST_MARKER + i,
            STARTS[i],
            secrets.token_urlsafe(12),
            camera_urls[i],
        )
        for i in range(count)
    )


def overhead_spec() -> SceneSpec:
    """The overhead camera and floor (robots are added live)."""
    return SceneSpec(floor_markers=(FloorMarker(10, 0.0, 0.0, 0.15),))


def overhead_specs(cameras: int) -> tuple[tuple[str, SceneSpec], ...]:
    """The overhead cameras by name: "top" alone, or "left" and "right" side by side, all
    seeing the origin marker (robots are added live)."""
    if cameras == 1:
        return (("top", overhead_spec()),)
    if cameras != MAX_CAMERAS:
        raise ValueError(f"the demo runs 1..{MAX_CAMERAS} overhead cameras, not {cameras}")
    return tuple((c.name, c.spec) for c in side_by_side((), overhead_spec().floor_markers))


def demo_bounds(cameras: int) -> tuple[float, float, float, float]:
    """The playing field (robot centres) for that many overhead cameras."""
    return BOUNDS if cameras == 1 else WIDE_BOUNDS


@dataclass(frozen=True)
class DemoCamera:
    """One overhead camera as arena.toml names it: its name, stream and calibration file."""

    name: str
    url: str
    calibration: Path


def write_demo_config(
    folder: Path,
    robots: tuple[DemoRobot, ...],
    overheads: Sequence[DemoCamera],
    gateway_port: int,
    quick_games: bool = False,
    game_lines: tuple[str, ...] = (),
    camera_latency_s: float = DEFAULT_LATENCY_S,
    silent_client_s: float | None = None,
) -> Path:
    """Write the robot cameras' calibration and arena.toml into `folder`; return the config path.

    The operator password is not written: the demo passes it to the server in memory.
    `quick_games` (bots alone): QUICK_GAME_LINES, so that a bot game ends within about half a minute.
    `game_lines`: more `[game]` lines after those (one of their keys again is a TOML error).
    `camera_latency_s`: every robot's, the latency its simulated camera is served with.
    `silent_client_s`: `[hub] silent_client_s` (None: not written, the default).
    """
    folder.mkdir(parents=True, exist_ok=True)
    fpv = write_calibration(folder / "robot-camera.yaml")
    x_min, y_min, x_max, y_max = demo_bounds(len(overheads))
    lines = [
        "# Written by `arena demo` at each start: the simulated arena on this machine.",
        "[markers]",
        'dictionary = "DICT_4X4_1000"',
        "",
        "[world]",
        'frame = "origin_marker"',
        "origin_marker = 10",
        "origin_marker_size_m = 0.15",
        "",
        "[gateway]",
        'host = "127.0.0.1"',
        f"main_port = {gateway_port}",
        f"pool_ports = [{gateway_port + 1}, {gateway_port + MAX_ROBOTS}]",
        "",
        "[game]",
        f"bounds_m = {{ x_min = {x_min}, y_min = {y_min}, x_max = {x_max}, y_max = {y_max} }}",
        *(QUICK_GAME_LINES if quick_games else ()),
        *game_lines,
        "",
    ]
    if silent_client_s is not None:
        lines += ["[hub]", f"silent_client_s = {silent_client_s}", ""]
    for kind, (x, y), size in OBSTACLES:
        lines += ["[[game.obstacles]]", f'type = "{kind}"', f"position = [{x}, {y}]"]
        lines += [f"size = {size}", ""]
    for camera in overheads:
        lines += [
            "[[cameras]]",
            f'name = "{camera.name}"',
            f'source = "{camera.url}/video"',
            f'calibration = "{camera.calibration.name}"',
            "",
        ]
    for robot in robots:
        lines += [
            "[[robots]]",
            f'name = "{robot.name}"',
            f"marker_id = {robot.marker_id}",
            *(f"{key} = {value}" for key, value in ROBOT.items()),
            f'token = "{robot.token}"',
            f'camera = "{robot.camera_url}/video"',
            f'camera_calibration = "{fpv.name}"',
            "camera_offset_m = { forward = 0.075, right = -0.05, up = -0.055 }",
            f"camera_latency_s = {camera_latency_s}",
            "",
        ]
    path = folder / "arena.toml"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
