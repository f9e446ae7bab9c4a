"""The odometry CSV reader: good rows sorted, every kind of bad row rejected and counted."""

from __future__ import annotations

from pathlib import Path

import pytest

from arena.config import ArenaConfig, parse_config
from arena.model.types import CameraPose, Pose2D, PoseSource, RobotPose
from arena.tracking import Tracker
from arena.tracking.odometry_csv import OdometryFileError, read_odometry


def _config() -> ArenaConfig:
    robot = {
        "marker_size_m": 0.11,
        "wheel_radius_m": 0.03,
        "wheel_distance_m": 0.12,
        "max_wheel_speed_rad_s": 10.0,
    }
    return parse_config({"robots": [{"name": "a", "marker_id": 4, **robot}]}, Path("arena.toml"))


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "odometry.csv"
    path.write_text(text)
    return path


def test_rows_are_validated_counted_and_sorted(tmp_path: Path) -> None:
    rows = [
        "t,robot,omega_left,omega_right",
        "0.2,a,1.0,2.0",
        "0.1,a,-1.5,1.5",
        "0.3,a,nan,1.0",
        "0.3,a,1.0,inf",
        "-0.01,a,1.0,1.0",
        "1e12,a,1.0,1.0",
        "0.4,a,14.9,1.0",  # 1.5 x 10 rad/s is still plausible
        "0.5,a,15.1,1.0",
        "0.6,b,1.0,1.0",
        "0.7,a,one,1.0",
        "0.8,a,1.0",
        "",
    ]
    log = read_odometry(_write(tmp_path, "\n".join(rows) + "\n"), _config())
    assert [s.t for s in log.samples] == [0.1, 0.2, 0.4]
    assert log.samples[0].omega_left == -1.5
    assert log.rejected == {
        "NaN/inf": 2,
        "negative time": 1,
        "huge time": 1,
        "implausible wheel speed": 1,
        "unknown robot": 1,
        "malformed": 2,
    }
    summary = log.summary()
    assert summary.startswith("odometry: 3 rows used, rejected ")
    assert "2 NaN/inf" in summary and "1 unknown robot" in summary


@pytest.mark.parametrize(
    ("text", "message"),
    [("", "header must be"), ("time,robot,l,r\n", "header must be"), (b"\xff\xfe", "cannot read")],
)
def test_unusable_files_are_one_clear_error(tmp_path: Path, text, message: str) -> None:
    path = tmp_path / "odometry.csv"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(OdometryFileError, match=message):
        read_odometry(path, _config())
    with pytest.raises(OdometryFileError, match="file not found"):
        read_odometry(tmp_path / "missing.csv", _config())


def test_camera_only_robot_gets_the_measured_pose_unsmoothed() -> None:
    poses: list[RobotPose] = []
    tracker = Tracker(_config(), poses.append)
    measured = [Pose2D(0.1 + 0.001 * (i % 2), 0.2, 0.3 + 0.002 * (i % 3)) for i in range(10)]
    for i, pose in enumerate(measured):
        tracker.add_camera_pose(CameraPose("a", 4, pose, i / 30, i, "top"))
    assert [p.pose for p in poses] == measured
    assert {p.source for p in poses} == {PoseSource.CAMERA}
    assert tracker.pose_at("a", 9 / 30).pose == measured[-1]


def test_plot_dead_reckoning_follows_the_wheels_from_the_first_camera_pose() -> None:
    """The plot's odometry-alone curve: v = r/2 (wR + wL), w = r/L (wR - wL), held per sample."""
    import math

    from arena.cli.track_plot import dead_reckoning
    from arena.model.kinematics import wheel_speeds
    from arena.model.types import OdometrySample

    r, wheels = 0.03, 0.12
    straight = wheel_speeds(0.2, 0.0, r, wheels)  # 0.2 m/s ahead
    spin = wheel_speeds(0.0, math.pi / 2, r, wheels)  # a quarter turn a second, on the spot
    samples = [OdometrySample("a", 0.9, *straight)]  # before the start: only sets the speeds
    samples += [OdometrySample("a", 1.0 + k / 10, *straight) for k in range(1, 11)]
    samples += [OdometrySample("a", 2.0 + k / 10, *spin) for k in range(1, 11)]
    out = dead_reckoning(1.0, Pose2D(0.5, 0.25, 0.0), samples, r, wheels)
    assert [t for t, _ in out] == pytest.approx([1.0 + k / 10 for k in range(21)])
    at_two = out[10][1]
    assert (at_two.x, at_two.y, at_two.yaw) == pytest.approx((0.7, 0.25, 0.0), abs=1e-9)
    # The sample at t = 2.0 still said "straight"; the spin starts after it and does not move x, y.
    end = out[-1][1]
    assert (end.x, end.y) == pytest.approx((0.72, 0.25), abs=1e-9)
    assert end.yaw == pytest.approx(math.pi / 2 * 0.9, abs=1e-9)
