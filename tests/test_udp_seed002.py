"""Seed 002's pose datagram: what its robot's receiver parses gives the marker where it is."""

from __future__ import annotations

import math
import socket
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from arena.config import ConfigError, parse_config
from arena.model.geometry import marker_object_points
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena.robots.fleet import RobotFleet
from arena.robots.udp import seed002_values
from arena.sim.ports import free_port_block
from tests.robots_kit import robot_table

SEED_WORLD = {
    "frame": "corner_markers",
    "corner_markers": {"bottom_left": 31, "bottom_right": 32, "top_left": 9, "top_right": 20},
    "corner_marker_size_m": 0.046,
    "width_m": 0.889,
    "height_m": 0.508,
}


def seed002_receive(data: bytes) -> list[float]:
    """What seed 002's robot does with a datagram."""
    text = data.decode()
    return [float(v) for v in text[1:-1].split(",")]


def true_corners(pose: Pose2D, size: float) -> np.ndarray:
    """The marker's corners 0..3 in the world: its printed frame (+y forward) turned to `pose`."""
    turn = pose.yaw - math.pi / 2  # marker +y onto the robot's heading
    rotation = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    return marker_object_points(size)[:, :2] @ rotation.T + (pose.x, pose.y)


def config(udp: str, *, world: dict[str, Any] | None = None, game: dict[str, Any] | None = None):
    base = free_port_block(3)
    data: dict[str, Any] = {
        "robots": [
            robot_table("drawer", 4, udp_pose=udp, udp_format="seed002", marker_size_m=0.05),
            robot_table("other", 5),
        ],
        "gateway": {"host": "127.0.0.1", "main_port": base, "pool_ports": [base + 1, base + 2]},
    }
    if world:
        data["world"] = world
    if game:
        data["game"] = game
    return parse_config(data, Path("test.toml"))


@pytest.mark.parametrize("yaw", [0.0, 0.7, math.pi / 2, 2.9, -1.2, -math.pi + 1e-3])
def test_values_are_centre_front_right_front_left_and_size_in_mm(yaw: float) -> None:
    pose = Pose2D(0.4321, 0.1234, yaw)
    values = seed002_values(RobotPose("r", 4, pose, 1.0, PoseSource.FUSED), 0.05, (0.889, 0.508))
    corners = true_corners(pose, 0.05) * 1000.0
    assert len(values) == 8
    np.testing.assert_allclose(values[0:2], (432.1, 123.4), atol=0.01)
    np.testing.assert_allclose(values[2:4], corners[1], atol=0.01)  # corner 1: front right
    np.testing.assert_allclose(values[4:6], corners[0], atol=0.01)  # corner 0: front left
    assert values[6:] == [889.0, 508.0]


async def test_the_seed_receiver_parses_each_pose_within_5_mm_over_udp() -> None:
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(("127.0.0.1", 0))
    receiver.settimeout(5.0)
    cfg = config(f"127.0.0.1:{receiver.getsockname()[1]}", world=SEED_WORLD)
    fleet = RobotFleet(cfg, lambda sample: None, lambda state: None)
    await fleet.start()
    try:
        rng = np.random.default_rng(2)
        for i in range(20):
            pose = Pose2D(*rng.uniform((0.0, 0.0), (0.889, 0.508)), rng.uniform(-math.pi, math.pi))
            fleet.on_pose(RobotPose("other", 5, pose, 1.0 + i, PoseSource.FUSED))  # no udp_pose
            fleet.on_pose(RobotPose("drawer", 4, pose, 1.0 + i, PoseSource.FUSED))
            cx, cy, x1, y1, x0, y0, width, height = seed002_receive(receiver.recv(2048))
            corners = true_corners(pose, 0.05) * 1000.0
            assert math.dist((cx, cy), (pose.x * 1000, pose.y * 1000)) < 5.0
            assert math.dist((x1, y1), corners[1]) < 5.0
            assert math.dist((x0, y0), corners[0]) < 5.0
            assert (width, height) == (889.0, 508.0)
        # An older pose and a non-finite one are not sent: the next datagram is the newest pose.
        fleet.on_pose(RobotPose("drawer", 4, Pose2D(0, 0, 0), 5.0, PoseSource.FUSED))
        fleet.on_pose(RobotPose("drawer", 4, Pose2D(math.nan, 0, 0), 30.0, PoseSource.FUSED))
        fleet.on_pose(RobotPose("drawer", 4, Pose2D(0.1, 0.2, 0.0), 31.0, PoseSource.FUSED))
        assert seed002_receive(receiver.recv(2048))[:2] == [100.0, 200.0]
        assert fleet.udp.sent == 21
    finally:
        await fleet.stop()
        receiver.close()


def test_arena_size_is_the_corner_rectangle_else_the_game_bounds_else_zero() -> None:
    assert config("127.0.0.1:9", world=SEED_WORLD).arena_size_m() == (0.889, 0.508)
    game = {"bounds_m": {"x_min": -0.5, "y_min": -0.25, "x_max": 1.0, "y_max": 0.75}}
    assert config("127.0.0.1:9", game=game).arena_size_m() == (1.5, 1.0)
    assert config("127.0.0.1:9").arena_size_m() == (0.0, 0.0)


def test_an_unknown_udp_format_names_the_key() -> None:
    data = {"robots": [robot_table("r", 4, udp_pose="127.0.0.1:9", udp_format="csv")]}
    with pytest.raises(ConfigError, match=r"robots\[0\]\.udp_format: 'csv' is not one of"):
        parse_config(data, Path("test.toml"))
