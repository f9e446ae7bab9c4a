"""What a player learns about their robot's camera on join: intrinsics scaled to the stream."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arena.app.game import robot_cameras
from arena.config import parse_config
from arena.vision.camera_model import CameraModel
from tests.robots_kit import robot_table


def test_intrinsics_are_scaled_to_the_640x480_stream(tmp_path: Path) -> None:
    matrix = np.array([[1000.0, 0, 639.5], [0, 1000.0, 479.5], [0, 0, 1]])
    CameraModel(matrix, np.array([0.1, -0.05, 0, 0, 0]), 1280, 960).save(tmp_path / "cam.yaml")
    robot = robot_table(
        "r1",
        4,
        camera="http://127.0.0.1:9/video",
        camera_calibration="cam.yaml",
        camera_offset_m={"forward": 0.07, "right": -0.05, "up": -0.05},
    )
    config = parse_config({"robots": [robot, robot_table("r2", 5)]}, tmp_path / "arena.toml")
    cameras = robot_cameras(config)
    one = cameras["r1"]
    assert one["url"] is True
    k = one["intrinsics"]
    assert (k["width"], k["height"], k["fx"], k["fy"]) == (640, 480, 500.0, 500.0)
    assert (k["cx"], k["cy"]) == (319.5, 239.5)
    assert k["dist"] == {"k1": 0.1, "k2": -0.05, "p1": 0.0, "p2": 0.0, "k3": 0.0}
    assert k["dist_coefficients"] == [0.1, -0.05, 0.0, 0.0, 0.0]
    assert one["offset_m"] == {"forward": 0.07, "right": -0.05, "up": -0.05}
    assert abs(one["mount"]["height"] - 0.05) < 1e-9  # marker at 0.1 m, camera 5 cm below it
    assert cameras["r2"]["intrinsics"] is None and cameras["r2"]["url"] is False
