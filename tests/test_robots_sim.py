"""The simulated robot: pure kinematics with slip and noise, ttl stop, CLI fleet over TCP."""

from __future__ import annotations

import asyncio
import itertools
import json
import math
import random
import subprocess
import sys
from pathlib import Path

import pytest

from arena.model.types import Pose2D, wrap_angle
from arena.robots.gateway import RobotGateway
from arena_robot_clients.sim import DriveModel, SimRobot, read_wheels, step
from tests.config_kit import loopback_gateway, write_config
from tests.polling import eventually
from tests.robots_kit import make_config, robot_table

REPO = Path(__file__).resolve().parent.parent
EXACT = DriveModel(encoder_noise=0.0, slip=0.0)


def drive(model, omega_left, omega_right, seconds, dt=0.05, seed=1):
    """Integrate for `seconds`; return the true pose and the dead-reckoned one from readings."""
    rng = random.Random(seed)
    pose = dead = Pose2D(0.0, 0.0, 0.0)
    for _ in range(round(seconds / dt)):
        reading = read_wheels(omega_left, omega_right, model, rng)
        pose = step(pose, omega_left, omega_right, dt, model, rng)
        dead = step(dead, reading.omega_left, reading.omega_right, dt, EXACT, rng)
    return pose, dead


def test_straight_line_and_spin_in_place_are_exact_without_imperfections():
    pose, _ = drive(EXACT, 10.0, 10.0, 2.0)
    assert pose.x == pytest.approx(10.0 * 0.0275 * 2.0) and pose.y == pytest.approx(0.0)
    pose, _ = drive(EXACT, -5.0, 5.0, 1.0)
    assert math.hypot(pose.x, pose.y) < 1e-9
    assert pose.yaw == pytest.approx(5.0 * 2 * 0.0275 / 0.114)
    pose, _ = drive(EXACT, 4.0, 6.0, 3.0)  # an arc stays on its circle
    v, w = 5.0 * 0.0275, 2.0 * 0.0275 / 0.114
    assert math.hypot(pose.x, pose.y - v / w) == pytest.approx(v / w)


def test_slip_and_noise_make_odometry_drift_from_the_truth():
    pose, dead = drive(DriveModel(encoder_noise=0.02, slip=0.05), 8.0, 8.0, 5.0)
    assert pose.x < 8.0 * 0.0275 * 5.0 * 0.98  # slip: the robot moves less than its wheels
    assert dead.x > pose.x  # and odometry believes it went further
    assert abs(dead.x - pose.x) < 0.1 * pose.x
    top = DriveModel(max_wheel_speed_rad_s=5.0, encoder_noise=0.0, slip=0.0)
    turned = step(Pose2D(0, 0, 0), 50.0, -50.0, 0.05, top, random.Random(0))
    assert turned.yaw == pytest.approx(-2 * 5.0 * 0.0275 / 0.114 * 0.05)  # at the top speed


def test_robot_simulator_and_scene_trajectory_drive_the_same_unicycle():
    """Wheel speeds of a scene's schedule, driven through the robot simulator, end on its poses."""
    from arena.sim.motion.trajectory import DriveSegment as Drive
    from arena.sim.motion.trajectory import ScriptedRobot

    schedule = (Drive(0.5, 0.2, 0.0), Drive(1.0, 0.1, math.pi / 2), Drive(0.5, 0.0, -2.0))
    scripted = ScriptedRobot("m", 1, Pose2D(0.3, -0.2, 2.5), schedule)
    model = DriveModel(scripted.wheel_radius_m, scripted.wheel_distance_m, 0.0, 0.0)
    pose, dt, rng = scripted.start, 0.01, random.Random(0)
    for k in range(200):
        pose = step(pose, *scripted.wheel_speeds(k * dt + dt / 2), dt, model, rng)
        expected = scripted.pose((k + 1) * dt)
        assert (pose.x, pose.y) == pytest.approx((expected.x, expected.y))
        assert abs(wrap_angle(pose.yaw - expected.yaw)) < 1e-9


async def test_sim_robot_moves_by_commands_and_stops_on_ttl():
    config = make_config(["s1"], pool_size=1)
    odometry = []
    gateway = RobotGateway(config, odometry.append, lambda state: None)
    await gateway.start()
    robot = SimRobot("s1", "127.0.0.1", config.gateway.main_port, model=EXACT, odometry_hz=20.0)
    robot.start()
    try:
        await eventually(lambda: robot.connected.is_set())
        for _ in range(10):
            gateway.drive("s1", 10.0, 10.0, ttl_s=0.3)
            await asyncio.sleep(0.05)
        assert robot.wheels == (10.0, 10.0)
        await asyncio.sleep(0.45)  # no more commands: the ttl runs out
        assert robot.wheels == (0.0, 0.0)
        x_stopped = robot.pose.x
        assert 0.1 < x_stopped < 0.3  # about 0.5-0.8 s at 0.275 m/s
        await asyncio.sleep(0.2)
        assert robot.pose.x == x_stopped
        assert any(s.omega_left == 10.0 for s in odometry)
        assert odometry[-1].omega_left == 0.0
    finally:
        await robot.close()
        await gateway.stop()


async def test_odometry_is_the_speeds_the_wheels_turn_at_from_its_time_on():
    """Integrated as the tracker does (each sample's speeds from its time to the next one's),
    the odometry of a start, a reversal and a stop is where the robot was at every tick."""
    config = make_config(["s1"], pool_size=1)
    odometry = []
    gateway = RobotGateway(config, odometry.append, lambda state: None)
    await gateway.start()
    instant = DriveModel(encoder_noise=0.0, slip=0.0, max_wheel_accel_rad_s2=1e9)
    robot = SimRobot("s1", "127.0.0.1", config.gateway.main_port, model=instant, odometry_hz=20.0)
    truth: dict[float, float] = {}  # tick time -> true x

    async def watch() -> None:
        while True:
            truth.update((t, pose.x) for t, pose, _ in robot.ticks)
            await asyncio.sleep(0.01)

    watcher = asyncio.create_task(watch())
    robot.start()
    try:
        await eventually(lambda: robot.connected.is_set())
        for speed, seconds in ((10.0, 0.4), (-10.0, 0.2), (0.0, 0.2)):
            start = robot.ticks[-1][0]
            while robot.ticks[-1][0] < start + seconds:  # the robot's own time
                gateway.drive("s1", speed, speed, ttl_s=0.3)
                await asyncio.sleep(0.02)
        await eventually(lambda: robot.pose_at[2] == (0.0, 0.0) and len(odometry) > 2)
    finally:
        watcher.cancel()
        await robot.close()
        await gateway.stop()
    ticks = sorted(truth)
    x, errors = truth[min(ticks, key=lambda t: abs(t - odometry[0].t))], []
    for a, b in itertools.pairwise(odometry):
        x += 0.0275 * (a.omega_left + a.omega_right) / 2 * (b.t - a.t)
        tick = min(ticks, key=lambda t: abs(t - b.t))  # the tick that sent b (same clock)
        if abs(tick - b.t) < 0.005:
            errors.append(abs(x - truth[tick]))
    assert robot.pose.x > 0.02 and len(errors) >= 10  # it went forward longer than back
    assert max(errors) < 1e-3  # a tick late would be 14 mm at 10 rad/s


@pytest.mark.slow
async def test_python_m_robot_clients_sim_runs_a_fleet():
    names = ["c1", "c2", "c3"]
    config = make_config(names, pool_size=3)
    gateway = RobotGateway(config, lambda s: None, lambda s: None)
    await gateway.start()
    try:
        child = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "arena_robot_clients.sim", "--port", str(config.gateway.main_port),
            "--names", ",".join(names), "--duration", "2.5", "--report",
            cwd=REPO, stdout=subprocess.PIPE,
        )  # fmt: skip
        await eventually(lambda: all(gateway.link_state(n).connected for n in names), 5.0)
        seqs = [gateway.drive(n, 1.0, 1.0) for n in names]
        stdout, _ = await child.communicate()
        report = json.loads(stdout)
        assert {name: [c[0] for c in report[name]] for name in names} == {
            name: [seq] for name, seq in zip(names, seqs, strict=True)
        }
        await eventually(lambda: not any(gateway.link_state(n).connected for n in names))
    finally:
        await gateway.stop()


async def test_python_m_robot_clients_sim_with_a_config_uses_its_robots_port_and_tokens(tmp_path):
    from arena.config import load_config

    write_config(
        tmp_path / "arena.toml",
        {
            "gateway": loopback_gateway(3),
            "robots": [robot_table("k1", 21), robot_table("k2", 22, token="sesame")],
        },
    )
    config = load_config(tmp_path / "arena.toml")
    gateway = RobotGateway(config, lambda s: None, lambda s: None)
    await gateway.start()
    try:
        child = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "arena_robot_clients.sim", "--config", str(tmp_path / "arena.toml"),
            "--duration", "1.5", cwd=REPO,
        )  # fmt: skip
        await eventually(lambda: all(gateway.link_state(n).connected for n in ("k1", "k2")), 5.0)
        assert await child.wait() == 0
        assert gateway.faults["bad_token"] == 0
    finally:
        await gateway.stop()


def test_wheel_speed_ramps_at_the_acceleration_limit_and_stops_at_the_top_speed() -> None:
    from arena_robot_clients.sim.physics import DriveModel, ramp

    model = DriveModel(max_wheel_speed_rad_s=10.0, max_wheel_accel_rad_s2=50.0)
    assert ramp(0.0, 8.0, 0.05, model) == pytest.approx(2.5)  # 50 rad/s² for 50 ms
    assert ramp(7.0, 8.0, 0.05, model) == pytest.approx(8.0)  # reached, not overshot
    assert ramp(9.0, 30.0, 1.0, model) == pytest.approx(10.0)  # never past the top speed
    assert ramp(2.0, -8.0, 0.02, model) == pytest.approx(1.0)  # braking is limited too
