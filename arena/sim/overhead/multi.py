"""Several overhead cameras over one wide arena: their scenes, and writing them to disk.

Each camera is a `SceneSpec` of its own (its place, tilt, roll, noise seed) over the same floor
markers and robots; side by side along x, neighbours overlapping. On disk every camera has its
own folder of frames (aligned by frame index) and calibration, and one arena.toml names them all.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from arena.sim.overhead.scenario import arena_toml, write_odometry
from arena.sim.overhead.scene import FloorMarker, SceneRenderer, SceneSpec, ScriptedRobot


@dataclass(frozen=True)
class OverheadCamera:
    """One camera of a multi-camera arena: its name and scene."""

    name: str
    spec: SceneSpec


def side_by_side(
    robots: tuple[ScriptedRobot, ...],
    floor_markers: tuple[FloorMarker, ...],
    centres_x: Sequence[float] = (-0.8, 0.8),
    **changes: object,
) -> tuple[OverheadCamera, ...]:
    """Cameras 2 m up above (x, 0) for each x of `centres_x` (each sees ~2.7 x 1.5 m): "left"
    and "right" for two, "cam1".. for more; each with its own tilt direction, roll and noise."""
    names = (
        ("left", "right") if len(centres_x) == 2 else [f"cam{i + 1}" for i in range(len(centres_x))]
    )
    cameras = []
    for i, (name, x) in enumerate(zip(names, centres_x, strict=True)):
        spec = SceneSpec(
            look_at=(x, 0.0),
            floor_markers=floor_markers,
            robots=robots,
            tilt_deg=8.0 if i % 2 else -8.0,
            roll_deg=1.5 - i,
            seed=1202 + 17 * i,
        )
        cameras.append(OverheadCamera(name, replace(spec, **changes) if changes else spec))  # type: ignore[arg-type]
    return tuple(cameras)


@dataclass(frozen=True)
class WrittenArena:
    """Paths of a multi-camera arena written to disk."""

    root: Path
    config: Path
    truth_csv: Path
    odometry_csv: Path
    frames: dict[str, Path]  # camera name -> its folder of frames


def multi_camera_toml(
    cameras: Sequence[OverheadCamera],
    sources: dict[str, str],
    calibrations: dict[str, str],
    world_lines: Sequence[str] = (),
) -> str:
    """arena.toml for the cameras: the first camera's scene's robots and world, one
    `[[cameras]]` entry each; `world_lines` are added to `[world]` (the map markers)."""
    first = cameras[0]
    text = arena_toml(first.spec, calibrations[first.name], sources[first.name])
    head, _, rest = text.partition("[[cameras]]")
    _, _, robots = rest.partition("[[robots]]")
    world = "\n".join(world_lines)
    entries = "".join(
        f'[[cameras]]\nname = "{c.name}"\nsource = "{sources[c.name]}"\n'
        f'calibration = "{calibrations[c.name]}"\n\n'
        for c in cameras
    )
    head = head.rstrip("\n") + ("\n" + world if world else "") + "\n\n"
    return head + entries + "[[robots]]" + robots


def write_multi_camera(
    root: Path,
    cameras: Sequence[OverheadCamera],
    frames: int,
    fps: float = 30.0,
    world_lines: Sequence[str] = (),
) -> WrittenArena:
    """Render `frames` frames of every camera to root/<camera>/NNNNNN.jpg, with each camera's
    calibration, one arena.toml, the truth (t, robot, pose, and which cameras see it) and the
    wheels' odometry."""
    root = Path(root)
    renderers = {c.name: SceneRenderer(c.spec) for c in cameras}
    folders = {c.name: root / c.name for c in cameras}
    for camera in cameras:
        folders[camera.name].mkdir(parents=True, exist_ok=True)
        renderers[camera.name].model.save(root / f"{camera.name}.yaml")
    config = root / "arena.toml"
    config.write_text(
        multi_camera_toml(
            cameras,
            {c.name: c.name for c in cameras},
            {c.name: f"{c.name}.yaml" for c in cameras},
            world_lines,
        ),
        encoding="utf-8",
    )
    robots = cameras[0].spec.robots
    truth = root / "truth.csv"
    with truth.open("w", newline="", encoding="utf-8") as fh:
        out = csv.writer(fh)
        out.writerow(["frame", "t", "robot", "x", "y", "yaw", "seen_by"])
        for n in range(frames):
            t = n / fps
            for camera in cameras:
                renderer = renderers[camera.name]
                image = renderer.render(t)
                (folders[camera.name] / f"{n:06d}.jpg").write_bytes(renderer.encode(image))
            for robot in robots:
                pose = robot.pose(t)
                seen = [c.name for c in cameras if renderers[c.name].visible(robot, pose)]
                xy_yaw = (f"{pose.x:.6f}", f"{pose.y:.6f}", f"{pose.yaw:.6f}")
                out.writerow([n, f"{t:.6f}", robot.name, *xy_yaw, " ".join(seen)])
    odometry = root / "odometry.csv"
    write_odometry(odometry, cameras[0].spec, frames / fps, 20.0)
    return WrittenArena(root, config, truth, odometry, folders)
