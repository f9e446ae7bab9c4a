"""The per-robot EKF: odometry prediction, camera correction, gating, late and lost measurements."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arena.model.ekf import EkfParams, RobotEkf, Verdict
from arena.model.kinematics import body_speeds, move, wheel_speeds
from arena.model.types import Pose2D, wrap_angle

R, L = 0.0275, 0.114


def _ekf(**params: float) -> RobotEkf:
    return RobotEkf(EkfParams(**params), R, L)


def _truth(t: float) -> Pose2D:
    """A robot driving a 0.4 m radius circle at 0.2 m/s, starting at (0.5, 0.2) heading +x."""
    return move(Pose2D(0.5, 0.2, 0.0), 0.2, 0.5, t)


def _drive(
    ekf: RobotEkf,
    seconds: float,
    hidden: tuple[float, float] = (math.inf, math.inf),
    seed: int = 1,
    wheel_noise: float = 0.05,
    camera_noise: float = 0.001,
) -> list[tuple[float, Pose2D]]:
    """Feed camera poses at 30 Hz (except while hidden) and odometry at 20 Hz; return estimates."""
    rng = np.random.default_rng(seed)
    wl, wr = wheel_speeds(0.2, 0.5, R, L)
    events = [(i / 30, "camera") for i in range(int(seconds * 30) + 1)]
    events += [(i / 20 + 0.004, "odometry") for i in range(int(seconds * 20))]
    out = []
    for t, kind in sorted(events):
        if kind == "odometry":
            ekf.add_odometry(t, wl + rng.normal(0, wheel_noise), wr + rng.normal(0, wheel_noise))
        elif not hidden[0] <= t < hidden[1]:
            true = _truth(t)
            noisy = Pose2D(
                true.x + rng.normal(0, camera_noise),
                true.y + rng.normal(0, camera_noise),
                true.yaw + rng.normal(0, math.radians(0.2)),
            )
            ekf.add_camera(t, noisy)
        estimate = ekf.estimate(t)
        if estimate is not None:
            out.append((t, estimate.pose))
    return out


def _error(pose: Pose2D, t: float) -> float:
    true = _truth(t)
    return math.hypot(pose.x - true.x, pose.y - true.y)


def test_kinematics_formulas_and_inverse() -> None:
    v, w = body_speeds(10.0, 12.0, R, L)
    assert v == pytest.approx(R / 2 * 22.0)
    assert w == pytest.approx(R / L * 2.0)
    assert body_speeds(*wheel_speeds(0.3, -1.2, R, L), R, L) == pytest.approx((0.3, -1.2))
    quarter = move(Pose2D(0, 0, 0), 0.5 * math.pi / 2, math.pi / 2, 1.0)
    assert (quarter.x, quarter.y, quarter.yaw) == pytest.approx((0.5, 0.5, math.pi / 2))


def test_nothing_before_the_first_camera_pose_and_odometry_alone_is_ignored() -> None:
    ekf = _ekf()
    assert ekf.add_odometry(0.0, 5.0, 5.0) is Verdict.IGNORED
    assert ekf.estimate() is None
    assert ekf.add_camera(0.1, Pose2D(0.3, 0.4, 1.0)) is Verdict.INITIALISED
    assert ekf.estimate().pose == Pose2D(0.3, 0.4, 1.0)


def test_odometry_predicts_along_the_arc() -> None:
    ekf = _ekf()
    ekf.add_camera(0.0, Pose2D(0.0, 0.0, 0.0))
    wl, wr = wheel_speeds(0.2, 0.5, R, L)
    for i in range(1, 41):
        ekf.add_odometry(i * 0.025, wl, wr)
    end = ekf.estimate(1.0).pose
    true = move(Pose2D(0, 0, 0), 0.2, 0.5, 1.0)
    # The very first sample starts from unknown speed, so allow one sample's worth of travel.
    assert math.hypot(end.x - true.x, end.y - true.y) < 0.006
    assert end.yaw == pytest.approx(true.yaw, abs=0.015)


def test_camera_corrects_drift_and_smooths_a_standing_robot() -> None:
    rng = np.random.default_rng(3)
    ekf = _ekf()
    ekf.add_camera(0.0, Pose2D(0.95, 2.0, 0.5))  # the first pose is 5 cm off
    raw, estimates = [], []
    for i in range(1, 300):
        z = Pose2D(1.0 + rng.normal(0, 0.002), 2.0 + rng.normal(0, 0.002), 0.5)
        ekf.add_camera(i / 30, z)
        raw.append(z.x)
        estimates.append(ekf.estimate().pose.x)
    assert np.mean(estimates[100:]) == pytest.approx(1.0, abs=0.0005)
    assert np.std(estimates[100:]) < 0.9 * np.std(raw[100:])


def test_gate_rejects_a_one_metre_jump_then_keeps_tracking() -> None:
    ekf = _ekf()
    _drive(ekf, 1.0)
    before = ekf.estimate(1.0).pose
    jump = Pose2D(before.x + 1.0, before.y, before.yaw)
    assert ekf.add_camera(1.0 + 1e-3, jump) is Verdict.REJECTED
    assert _error(ekf.estimate(1.0 + 1e-3).pose, 1.0) < 0.005
    assert ekf.add_camera(1.02, _truth(1.02)) is Verdict.ACCEPTED


def test_a_robot_moved_by_hand_is_reacquired_not_locked_out() -> None:
    ekf = _ekf()
    _drive(ekf, 1.0)
    far = Pose2D(0.0, 1.5, 2.0)
    verdicts = [ekf.add_camera(1.0 + i / 30, far) for i in range(1, 6)]
    assert verdicts[:4] == [Verdict.REJECTED] * 4
    assert verdicts[4] is Verdict.REACQUIRED
    assert ekf.estimate().pose.y == pytest.approx(1.5)


def test_a_late_camera_pose_is_applied_at_its_capture_time() -> None:
    wl, wr = wheel_speeds(0.2, 0.0, R, L)
    in_order, late = _ekf(), _ekf()
    for ekf in (in_order, late):
        ekf.add_camera(0.0, Pose2D(0.0, 0.0, 0.0))
    for i in range(1, 21):
        t = i * 0.05
        in_order.add_odometry(t, wl, wr)
        if i == 10:
            in_order.add_camera(0.5 + 1e-3, Pose2D(0.105, 0.01, 0.02))
    for i in range(1, 21):
        late.add_odometry(i * 0.05, wl, wr)
    assert late.add_camera(0.5 + 1e-3, Pose2D(0.105, 0.01, 0.02)) is Verdict.ACCEPTED
    a, b = in_order.estimate(), late.estimate()
    assert a.t == b.t == pytest.approx(1.0)
    assert (b.pose.x, b.pose.y, b.pose.yaw) == pytest.approx((a.pose.x, a.pose.y, a.pose.yaw))
    np.testing.assert_allclose(b.covariance, a.covariance, atol=1e-12)
    # The late pose moved the present estimate (sideways offset 1 cm at t=0.5).
    assert b.pose.y > 0.005


def test_the_filtered_belief_at_a_past_time_uses_the_measurements_up_to_then_alone() -> None:
    ekf = _ekf()
    wl, wr = wheel_speeds(0.0, 0.0, R, L)
    ekf.add_camera(0.0, Pose2D(0.0, 0.0, 0.0))
    ekf.add_odometry(0.01, wl, wr)
    ekf.add_camera(0.5, Pose2D(0.0, 0.0, 0.2))
    ekf.add_odometry(0.6, *wheel_speeds(0.0, 1.0, R, L))  # starts turning after the frame
    at_frame = ekf.filtered(0.5)
    assert at_frame is not None and at_frame.t == 0.5
    # The frame's pose as the camera saw it (standing: nearly all of it), not the turn since.
    assert at_frame.pose.yaw == pytest.approx(0.2, abs=0.01)
    # After it the wheels' 1 rad/s carries it on.
    assert ekf.filtered(0.7).pose.yaw == pytest.approx(ekf.filtered(0.6).pose.yaw + 0.1)
    assert ekf.estimate().t == 0.6
    # A late frame of before 0.5 is put in its place and the belief at 0.5 replayed with it.
    ekf.add_camera(0.3, Pose2D(0.0, 0.0, 0.1))
    assert ekf.filtered(0.3).pose.yaw == pytest.approx(0.1, abs=0.01)
    replayed = ekf.filtered(0.5)
    assert replayed.w < at_frame.w - 0.05  # 0.1 rad in 0.2 s, not 0.2 rad in 0.5 s
    assert 0.1 < ekf.filtered(0.4).pose.yaw < 0.2


def test_no_filtered_belief_before_the_first_pose_or_the_history() -> None:
    ekf = _ekf(history_s=0.5)
    assert ekf.filtered(1.0) is None
    _drive(ekf, 2.0)
    assert ekf.filtered(0.5) is None
    assert ekf.filtered(1.9) is not None


def test_a_pose_older_than_the_history_is_refused() -> None:
    ekf = _ekf(history_s=0.5)
    _drive(ekf, 2.0)
    assert ekf.add_camera(1.0, _truth(1.0)) is Verdict.TOO_OLD
    assert ekf.counts[Verdict.TOO_OLD] == 1


def test_one_second_occlusion_with_good_odometry_stays_within_3cm() -> None:
    ekf = _ekf()
    out = _drive(ekf, 4.0, hidden=(2.0, 3.0))
    hidden = [(t, p) for t, p in out if 2.0 <= t < 3.0]
    assert len(hidden) >= 45  # poses keep coming from odometry
    worst = max(_error(p, t) for t, p in hidden)
    assert worst < 0.03
    # And the camera pulls it back in once seen again.
    assert _error(out[-1][1], out[-1][0]) < 0.003


def test_yaw_is_not_rounded_and_wraps_across_pi() -> None:
    ekf = _ekf()
    ekf.add_camera(0.0, Pose2D(0.0, 0.0, 0.0123))
    assert ekf.estimate().pose.yaw == pytest.approx(0.0123, abs=1e-12)
    ekf.reset()
    for i in range(30):
        yaw = math.pi - 0.01 if i % 2 else -math.pi + 0.01
        assert ekf.add_camera(i / 30, Pose2D(0.0, 0.0, yaw)) is not Verdict.REJECTED
    assert abs(wrap_angle(ekf.estimate().pose.yaw - math.pi)) < 0.011


def test_non_finite_inputs_are_ignored() -> None:
    ekf = _ekf()
    assert ekf.add_camera(0.0, Pose2D(math.nan, 0.0, 0.0)) is Verdict.IGNORED
    assert ekf.add_odometry(0.0, math.inf, 0.0) is Verdict.IGNORED
    assert ekf.estimate() is None


@pytest.mark.parametrize("with_odometry", [False, True])
def test_abrupt_starts_stops_and_turns_are_not_gated_out(with_odometry: bool) -> None:
    """Speed steps within one frame (a robot braking hard, a turn on the spot) are real motion."""
    from arena.sim.overhead.scene import DriveSegment, ScriptedRobot

    robot = ScriptedRobot(
        "a",
        1,
        Pose2D(0, 0, 0),
        (
            DriveSegment(0.5, 0, 0),
            DriveSegment(0.8, 0.5, 0),
            DriveSegment(1.0, 0, math.pi),
            DriveSegment(0.5, 0.5, -2),
            DriveSegment(0.3, -0.4, 4),
        ),
    )
    rng = np.random.default_rng(2)
    ekf = _ekf()
    worst = 0.0
    for i in range(300):
        t = i / 30
        if with_odometry and i % 2 == 0:  # 15 Hz, sampled 10 ms before the frame
            left, right = robot.wheel_speeds(t - 0.01)
            ekf.add_odometry(t - 0.01, left + rng.normal(0, 0.05), right + rng.normal(0, 0.05))
        true = robot.pose(t)
        z = Pose2D(true.x + rng.normal(0, 1e-3), true.y + rng.normal(0, 1e-3), true.yaw)
        ekf.add_camera(t, z)
        pose = ekf.estimate(t).pose
        worst = max(worst, math.hypot(pose.x - true.x, pose.y - true.y))
    assert ekf.counts[Verdict.REJECTED] == 0
    assert worst < 0.005
