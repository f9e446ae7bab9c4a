"""Path following, pure parts and simulator runs: pure pursuit vs the seed's steering."""

from __future__ import annotations

import math

import pytest

from arena.model.kinematics import body_speeds
from arena.model.paths import polyline, split_legs
from arena.model.pursuit import (
    Command,
    LegPhase,
    Limits,
    advance,
    limit_wheels,
    make_pure_pursuit,
    predict,
    start_path,
)
from arena.model.seed_steering import (
    WaypointState,
    advance_waypoint,
    make_seed_steering,
    resample,
)
from arena.model.types import Pose2D
from arena.sim.motion.follow import PursuitDriver, SeedDriver, SimSettings, cross_track, simulate
from arena.sim.motion.shapes import PATHS, circle, start_pose, zigzag


def test_polyline_projection_lookahead_and_distance() -> None:
    path = polyline([(0, 0), (1, 0), (1, 1)])
    assert path.length == pytest.approx(2.0)
    assert path.point_at(1.5) == pytest.approx((1.0, 0.5))
    assert path.project(0.4, 0.3) == pytest.approx(0.4)
    assert path.distance(0.4, -0.02) == pytest.approx(0.02)
    # the window keeps progress from jumping to a later part of the path
    assert path.project(1.0, 0.9, 0.0, 0.5) == pytest.approx(0.5)
    (gx, gy), s = path.lookahead(0.0, 0.0, 0.0, 0.3)
    assert math.hypot(gx, gy) == pytest.approx(0.3, abs=0.006) and s == pytest.approx(
        0.3, abs=0.006
    )
    with pytest.raises(ValueError):
        polyline([(1, 1), (1, 1)])


def test_legs_are_cut_only_at_sharp_corners() -> None:
    assert len(split_legs(circle())) == 1
    assert len(split_legs(zigzag(30.0, legs=4))) == 4
    assert len(split_legs([(0, 0), (1, 0), (2, 0.3)])) == 1  # a 17 degree bend is driven through


def test_wheel_limit_keeps_the_curvature() -> None:
    left, right = limit_wheels(0.5, 2.0, 0.03, 0.12, max_wheel=10.0)
    assert max(abs(left), abs(right)) == pytest.approx(10.0)
    v, omega = body_speeds(left, right, 0.03, 0.12)
    assert omega / v == pytest.approx(2.0 / 0.5)
    assert limit_wheels(0.1, 0.0, 0.03, 0.12, 10.0) == pytest.approx((0.1 / 0.03, 0.1 / 0.03))


def test_prediction_drives_the_commands_in_flight() -> None:
    pose = Pose2D(0.0, 0.0, 0.0)
    commands = [Command(-1.0, 0.1, 0.0), Command(0.05, 0.0, 1.0), Command(0.15, 0.2, 0.0)]
    predicted = predict(pose, 0.0, commands, 0.25)
    # 0.05 s straight at 0.1 m/s, 0.1 s turning in place at 1 rad/s, 0.1 s at 0.2 m/s
    assert predicted.yaw == pytest.approx(0.1)
    assert predicted.x == pytest.approx(0.005 + 0.02 * math.cos(0.1))
    assert predicted.y == pytest.approx(0.02 * math.sin(0.1))


def test_turns_in_place_first_then_drives_and_stops_at_the_end() -> None:
    controller = make_pure_pursuit()
    state = start_path([(0.0, 0.0), (1.0, 0.0)])
    facing_away = Pose2D(0.0, 0.0, 2.0)
    state = advance(state, facing_away)
    assert state.phase is LegPhase.TURN
    v, omega = controller(facing_away, state)
    assert v == 0.0 and omega < 0  # turns right toward the path, on the spot
    aligned = Pose2D(0.0, 0.0, 0.0)
    state = advance(state, aligned)
    assert state.phase is LegPhase.DRIVE
    v, omega = controller(Pose2D(0.3, 0.01, 0.0), advance(state, Pose2D(0.3, 0.01, 0.0)))
    assert v == pytest.approx(Limits().speed, rel=0.05) and omega < 0  # back to the line
    for x in (0.2, 0.4, 0.6, 0.8, 0.99):
        state = advance(state, Pose2D(x, 0.0, 0.0))
    assert controller(Pose2D(0.99, 0.0, 0.0), state)[0] < 0.1  # slows into the stop
    assert advance(state, Pose2D(0.999, 0.0, 0.0)).done


def test_progress_never_skips_ahead_on_a_closed_path() -> None:
    state = advance(start_path(circle()), Pose2D(0.8, 0.2, 0.0))
    state = advance(state, Pose2D(0.8, 0.2, 0.0))  # at the start, which is also the end
    assert state.phase is LegPhase.DRIVE and state.s < 0.05


def test_seed_steering_turns_toward_the_goal() -> None:
    steer = make_seed_steering(speed=0.1, wheel_distance=0.1)
    pose = Pose2D(0.0, 0.0, 0.0)
    assert steer(pose, WaypointState(((1.0, 0.0),))) == (0.1, 0.0)
    v, omega = steer(pose, WaypointState(((0.3, 0.05),)))
    assert 0 < v < 0.1 and omega > 0  # a little to the left: slow left turn
    v, omega = steer(pose, WaypointState(((-0.3, -0.05),)))
    assert v == pytest.approx(0.05) and omega == pytest.approx(-1.0)  # behind, right: fast
    state = advance_waypoint(WaypointState(((0.01, 0.0), (0.5, 0.0))), pose)
    assert state.index == 1
    points = resample([(0.0, 0.0), (0.025, 0.0), (0.025, 0.03)], 0.01)
    assert len(points) == 7 and points[-1] == (0.025, 0.03)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_simulated_run_meets_the_error_bounds_and_beats_the_seed(name: str) -> None:
    """Each path at 0.15 m/s with latency, noise and slip: RMS <= 1 cm, max <= 3 cm, RMS at
    most a third of the seed steering's on the same path."""
    points = PATHS[name]()
    settings = SimSettings()
    limits = Limits(speed=0.15)
    ours = PursuitDriver(make_pure_pursuit(limits), points, settings.latency, limits)
    trace = simulate([ours], [start_pose(points)], settings, seed=7)[0]
    assert trace.finished_at is not None
    end = trace.poses[-1]
    assert math.dist((end.x, end.y), points[-1]) < 0.01  # stopped at its end
    rms, top = cross_track(points, trace.poses[::5])
    seed = simulate([SeedDriver(make_seed_steering(), points)], [start_pose(points)], settings, 7)
    seed_rms, _ = cross_track(points, seed[0].poses[::5])
    assert rms <= 0.01 and top <= 0.03
    assert rms <= seed_rms / 3
