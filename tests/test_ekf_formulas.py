"""The EKF's written-out arithmetic against the numpy formulas it replaced, through the filter.

The reference functions below are the filter's earlier numpy code (generic F P F' + Q, the
Joseph form with H = [I3 0] as a matrix, np.linalg.solve for the gate and the gain). Patched
into arena.model.ekf they drive the same replay, gating and reacquisition as the written-out
ones, so random runs of both must give the same verdicts and the same beliefs to rounding.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from arena.model import ekf
from arena.model.ekf import EkfParams, RobotEkf, Verdict
from arena.model.kinematics import move, wheel_speeds
from arena.model.types import Pose2D, wrap_angle

R, L = 0.0275, 0.114
TOLERANCE = 1e-12


def _matrix(a: np.ndarray) -> Any:
    return tuple(tuple(row) for row in a.tolist())


def _reference_predict(x: Any, p: Any, dt: float, params: EkfParams) -> tuple[Any, Any]:
    if dt <= 0:
        return x, p
    x, p = np.array(x), np.array(p)
    v, w, yaw = x[3], x[4], x[2]
    mid = yaw + 0.5 * w * dt
    c, s = math.cos(mid), math.sin(mid)
    out = x.copy()
    out[0] += v * dt * c
    out[1] += v * dt * s
    out[2] = wrap_angle(yaw + w * dt)
    f = np.array(
        [
            [1.0, 0.0, -v * dt * s, dt * c, -0.5 * v * dt * dt * s],
            [0.0, 1.0, v * dt * c, dt * s, 0.5 * v * dt * dt * c],
            [0.0, 0.0, 1.0, 0.0, dt],
            [0.0, 0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 1.0],
        ]
    )
    qa, qw = params.accel_sigma**2, params.yaw_accel_sigma**2
    slip_xy, slip_yaw = params.slip_sigma_xy**2 * dt, params.slip_sigma_yaw**2 * dt
    a3, a2 = qa * dt**3 / 3, qa * dt**2 / 2
    w3, w2 = qw * dt**3 / 3, qw * dt**2 / 2
    q = np.array(
        [
            [slip_xy + a3 * (c * c), a3 * (c * s), 0.0, a2 * c, 0.0],
            [a3 * (s * c), slip_xy + a3 * (s * s), 0.0, a2 * s, 0.0],
            [0.0, 0.0, slip_yaw + w3, 0.0, w2],
            [a2 * c, a2 * s, 0.0, qa * dt, 0.0],
            [0.0, 0.0, w2, 0.0, qw * dt],
        ]
    )
    return tuple(out.tolist()), _matrix(f @ p @ f.T + q)


def _reference_drive(x: Any, p: Any, v: float, w: float, r_v: float, r_w: float) -> tuple[Any, Any]:
    out, p = np.array(x), np.array(p)
    out[3:] = v, w
    p[3:, :] = 0.0
    p[:, 3:] = 0.0
    p[3:, 3:] = np.diag([r_v, r_w])
    return tuple(out.tolist()), _matrix(p)


def _reference_correct(x: Any, p: Any, z: Any, r_xy: float, r_yaw: float) -> tuple[Any, ...]:
    x, p = np.array(x), np.array(p)
    innovation = np.array(z) - x[:3]
    innovation[2] = wrap_angle(innovation[2])
    r = np.diag([r_xy, r_xy, r_yaw])
    h = np.eye(3, 5)
    s = h @ p @ h.T + r
    distance2 = float(innovation @ np.linalg.solve(s, innovation))
    k = np.linalg.solve(s, h @ p).T
    out = x + k @ innovation
    out[2] = wrap_angle(out[2])
    a = np.eye(5) - k @ h
    return distance2, tuple(out.tolist()), _matrix(a @ p @ a.T + k @ r @ k.T)


def _inputs(seed: int) -> Iterator[tuple[str, float, tuple[float, ...]]]:
    """A robot driving random arcs and stops for 12 s: camera poses at 30 Hz (noisy, some with
    their own sigma, some missing, some late or too late, a few far outliers, a pick-up and
    put-back, one non-finite) and wheel speeds at 20 Hz (noisy, some missing, some late), in
    the order they arrive."""
    rng = np.random.default_rng(seed)
    segments = []  # (start, pose there, v, w)
    start, pose = 0.0, Pose2D(1.0, 0.5, 0.3)
    while start < 12.0:
        v, w = rng.uniform(-0.3, 0.4) * (rng.random() < 0.8), rng.uniform(-3.0, 3.0)
        segments.append((start, pose, v, w))
        length = rng.uniform(0.1, 1.5)
        start, pose = start + length, move(pose, v, w, length)

    def truth(t: float) -> tuple[Pose2D, float, float]:
        start, pose, v, w = next(s for s in reversed(segments) if s[0] <= t)
        return move(pose, v, w, t - start), v, w

    picked_up = rng.uniform(6.0, 9.0)
    arrivals = [(5.0, "camera", 5.0, (math.nan, 0.0, 0.0, 0.0, 0.0))]
    for i in range(360):
        t = i / 30
        pose = truth(t)[0]
        if rng.random() < 0.02:
            pose = Pose2D(pose.x + 0.3, pose.y, pose.yaw)  # a marker misread far away
        if picked_up <= t < picked_up + 0.6:
            pose = Pose2D(pose.x - 0.5, pose.y + 0.4, pose.yaw + 2.0)  # carried by hand
        if rng.random() < 0.1:
            continue
        sigma = float(rng.choice([0.0, 0.001, 0.004]))
        z = (
            pose.x + rng.normal(0, 0.001),
            pose.y + rng.normal(0, 0.001),
            wrap_angle(pose.yaw + rng.normal(0, 0.004)),
            sigma,
            sigma * 3,
        )
        arrivals.append((t + rng.choice([0.0, 0.0, 0.0, 0.05, 0.4, 1.5]), "camera", t, z))
    for i in range(240):
        t = i / 20 + 0.003
        _, v, w = truth(t)
        wl, wr = wheel_speeds(v, w, R, L)
        speeds = (wl + rng.normal(0, 0.1), wr + rng.normal(0, 0.1))
        if rng.random() < 0.9:
            arrivals.append((t + rng.choice([0.0, 0.0, 0.12]), "odometry", t, speeds))
    for _, kind, t, z in sorted(arrivals, key=lambda a: (a[0], a[2])):
        yield kind, t, z


def _run(seed: int) -> list[tuple[Verdict, list[float], Any]]:
    """Each input's verdict and then the belief, now and at the input's time."""
    filt = RobotEkf(EkfParams(), R, L)
    out = []
    for kind, t, z in _inputs(seed):
        if kind == "camera":
            verdict = filt.add_camera(t, Pose2D(*z[:3]), z[3], z[4])
        else:
            verdict = filt.add_odometry(t, *z)
        for estimate in (filt.estimate(), filt.filtered(t)):
            if estimate is not None:
                pose = estimate.pose
                belief = [estimate.t, pose.x, pose.y, pose.yaw, estimate.v, estimate.w]
                out.append((verdict, belief, np.array(estimate.covariance)))
    return out


@pytest.mark.parametrize("seed", range(8))
def test_the_written_out_filter_matches_the_numpy_formulas(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    with monkeypatch.context() as patch:
        patch.setattr(ekf, "predict", _reference_predict)
        patch.setattr(ekf, "drive", _reference_drive)
        patch.setattr(ekf, "correct", _reference_correct)
        reference = _run(seed)
    new = _run(seed)
    verdicts = [v for v, _, _ in reference]
    assert [v for v, _, _ in new] == verdicts
    # The runs go through every branch of the filter.
    assert set(verdicts) == set(Verdict)
    for (_, x_ref, p_ref), (_, x_new, p_new) in zip(reference, new, strict=True):
        np.testing.assert_allclose(x_new, x_ref, rtol=TOLERANCE, atol=TOLERANCE)
        # Each covariance to 1e-12 of its scale, sqrt(Pii Pjj): correlations to 1e-12.
        scale = np.sqrt(np.outer(np.diag(p_ref), np.diag(p_ref)))
        assert np.all(np.abs(p_new - p_ref) <= TOLERANCE * scale)
