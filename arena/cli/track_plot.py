"""`arena track --plot`: x, y and yaw over time from the camera, wheel odometry and the fusion."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from arena.cli.track_run import TrackHistory
from arena.config import ArenaConfig
from arena.model.kinematics import body_speeds, move
from arena.model.types import OdometrySample, Pose2D

_MAX_ROBOTS = 6  # more lines than this make the figure unreadable


def dead_reckoning(
    start_t: float, start: Pose2D, samples: list[OdometrySample], radius: float, distance: float
) -> list[tuple[float, Pose2D]]:
    """Odometry alone from a start pose: each sample's speeds held until the next sample."""
    out = [(start_t, start)]
    pose, t, speeds = start, start_t, None
    for sample in samples:
        if sample.t < start_t:
            speeds = body_speeds(sample.omega_left, sample.omega_right, radius, distance)
            continue
        if speeds is not None:
            pose = move(pose, *speeds, sample.t - t)
        t = sample.t
        speeds = body_speeds(sample.omega_left, sample.omega_right, radius, distance)
        out.append((t, pose))
    return out


def _column(values: list[float], row: int) -> list[float]:
    """Row 2 is yaw: unwrapped, so a turn through +-pi draws as one line, not a zigzag."""
    if row != 2 or not values:
        return values
    import numpy as np

    return np.unwrap(np.asarray(values)).tolist()


def plot_tracks(history: TrackHistory, path: Path, config: ArenaConfig | None = None) -> None:
    """Write a PNG with one row per quantity (x, y, yaw) and one colour per robot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robots = sorted(set(history.camera) | set(history.published))[:_MAX_ROBOTS]
    by_robot: dict[str, list[OdometrySample]] = defaultdict(list)
    for sample in history.odometry:
        by_robot[sample.robot].append(sample)
    figure, axes = plt.subplots(3, 1, figsize=(11, 8), sharex=True)
    colours = plt.get_cmap("tab10")
    for index, robot in enumerate(robots):
        colour = colours(index % 10)
        camera = history.camera.get(robot, [])
        published = history.published.get(robot, [])
        odometry: list[tuple[float, Pose2D]] = []
        robot_config = config.robot(robot) if config is not None else None
        if camera and by_robot.get(robot) and robot_config is not None:
            t0, x0, y0, yaw0 = camera[0]
            t_end = max(camera[-1][0], published[-1].t if published else 0.0)
            odometry = dead_reckoning(
                t0,
                Pose2D(x0, y0, yaw0),
                [s for s in by_robot[robot] if s.t <= t_end],
                robot_config.wheel_radius_m,
                robot_config.wheel_distance_m,
            )
        for row, axis in enumerate(axes):
            if camera:
                axis.plot(
                    [c[0] for c in camera],
                    _column([c[row + 1] for c in camera], row),
                    ".",
                    color=colour,
                    markersize=3,
                    label=f"{robot} camera" if row == 0 else None,
                )
            if odometry:
                values = _column([(p.x, p.y, p.yaw)[row] for _, p in odometry], row)
                axis.plot(
                    [t for t, _ in odometry],
                    values,
                    "--",
                    color=colour,
                    linewidth=1,
                    label=f"{robot} odometry" if row == 0 else None,
                )
            if published:
                values = _column([(p.pose.x, p.pose.y, p.pose.yaw)[row] for p in published], row)
                axis.plot(
                    [p.t for p in published],
                    values,
                    "-",
                    color=colour,
                    linewidth=1.2,
                    alpha=0.8,
                    label=f"{robot} fused" if row == 0 else None,
                )
    for axis, name in zip(axes, ("x (m)", "y (m)", "yaw (rad, unwrapped)"), strict=True):
        axis.set_ylabel(name)
        axis.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    if robots:
        axes[0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[0].set_title("Camera (dots), wheel odometry alone (dashed), published track (line)")
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
