"""Per-robot extended Kalman filter: unicycle state, wheel odometry and camera poses, replayable."""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from enum import StrEnum
from operator import attrgetter
from typing import NamedTuple

from arena.model.kinematics import body_speeds
from arena.model.types import Pose2D, wrap_angle

X, Y, YAW, V, W = range(5)
Vector5 = tuple[float, float, float, float, float]
# A covariance, row by row. Kept exactly symmetric (every function below builds it from its
# upper triangle with `_symmetric`), so they read its upper triangle alone.
Matrix5 = tuple[Vector5, Vector5, Vector5, Vector5, Vector5]


@dataclass(frozen=True, slots=True)
class EkfParams:
    """Noise model and gating of the filter (SI units; sigmas are standard deviations)."""

    camera_sigma_xy: float = 0.002
    camera_sigma_yaw: float = math.radians(0.3)
    wheel_sigma: float = 0.1  # rad/s per wheel
    accel_sigma: float = 3.0  # m/s^2 (white, per sqrt(s)): robots brake and start hard
    yaw_accel_sigma: float = 30.0  # rad/s^2: a turn on the spot starts within a frame or two
    slip_sigma_xy: float = 0.003  # m/sqrt(s): wheels slip, the floor is not flat
    slip_sigma_yaw: float = 0.02  # rad/sqrt(s)
    gate_sigma: float = 4.0  # Mahalanobis distance beyond which a camera pose is an outlier
    reacquire_after: int = 5  # consecutive outliers that mean the robot really is elsewhere
    history_s: float = 1.0  # how late a measurement may arrive and still be applied


class Verdict(StrEnum):
    """What the filter did with one measurement."""

    INITIALISED = "initialised"
    ACCEPTED = "accepted"
    REJECTED = "rejected"
    REACQUIRED = "reacquired"
    TOO_OLD = "too_old"
    IGNORED = "ignored"


class Estimate(NamedTuple):
    """The filter's belief at one instant: pose, body speeds and covariance of (x, y, yaw, v, w).

    A named tuple, not a frozen dataclass, for the same reason as _State: the tracker asks for
    one or two per camera pose.
    """

    t: float
    pose: Pose2D
    v: float
    w: float
    covariance: Matrix5


class _State(NamedTuple):
    """A snapshot the filter can be rewound to when a late measurement arrives.

    A named tuple rather than a frozen dataclass: one is made per measurement applied (several
    per camera pose when later ones are replayed), and a frozen dataclass's __init__ took a
    microsecond and a half of the few it costs.
    """

    t: float
    x: Vector5 | None  # None until the first camera pose
    p: Matrix5 | None
    outlier_streak: int = 0
    last_camera_t: float = -math.inf
    last_odometry_t: float = -math.inf


@dataclass(slots=True)
class _Event:
    """One measurement in the replay history, with the state right after applying it."""

    t: float
    kind: str  # "camera" or "odometry"
    z: tuple[float, ...]
    after: _State
    verdict: Verdict = Verdict.IGNORED


class RobotEkf:
    """Fuses one robot's camera poses and wheel speeds; measurements may arrive late."""

    def __init__(self, params: EkfParams, wheel_radius: float, wheel_distance: float) -> None:
        """Create an uninitialised filter for a robot with the given wheel geometry."""
        self.params = params
        self.wheel_radius = wheel_radius
        self.wheel_distance = wheel_distance
        self._camera_xy2 = params.camera_sigma_xy**2
        self._camera_yaw2 = params.camera_sigma_yaw**2
        self._gate2 = params.gate_sigma**2
        # Independent wheel noise through v = r/2 (wR + wL), w = r/L (wR - wL).
        s2 = params.wheel_sigma**2
        self._r_v = 2 * s2 * (wheel_radius / 2) ** 2
        self._r_w = 2 * s2 * (wheel_radius / wheel_distance) ** 2
        self.counts: dict[Verdict, int] = dict.fromkeys(Verdict, 0)  # kept across resets
        self.reset()

    def reset(self) -> None:
        """Forget the belief: the next camera pose initialises the track again."""
        self._base = _State(t=-math.inf, x=None, p=None)
        self._events: list[_Event] = []

    @property
    def state(self) -> _State:
        """The state after the newest measurement."""
        return self._events[-1].after if self._events else self._base

    @property
    def initialised(self) -> bool:
        """Whether a camera pose has anchored the track."""
        return self.state.x is not None

    @property
    def last_camera_t(self) -> float:
        """Capture time of the newest accepted camera pose (-inf when none)."""
        return self.state.last_camera_t

    @property
    def last_odometry_t(self) -> float:
        """Time of the newest odometry sample (-inf when none)."""
        return self.state.last_odometry_t

    def add_camera(
        self, t: float, pose: Pose2D, sigma_xy: float = 0.0, sigma_yaw: float = 0.0
    ) -> Verdict:
        """Apply a camera pose captured at time t.

        `sigma_xy`/`sigma_yaw` are this measurement's own expected error (the camera's view of
        the marker), added to the filter's camera noise, which models what every camera shares.
        """
        z = (float(pose.x), float(pose.y), float(pose.yaw), float(sigma_xy), float(sigma_yaw))
        if not all(map(math.isfinite, (t, *z))) or sigma_xy < 0 or sigma_yaw < 0:
            return self._count(Verdict.IGNORED)
        return self._insert(t, "camera", z)

    def add_odometry(self, t: float, omega_left: float, omega_right: float) -> Verdict:
        """Apply wheel speeds (rad/s) measured at time t."""
        if not all(map(math.isfinite, (t, omega_left, omega_right))):
            return self._count(Verdict.IGNORED)
        v, w = body_speeds(omega_left, omega_right, self.wheel_radius, self.wheel_distance)
        return self._insert(t, "odometry", (float(v), float(w)))

    def estimate(self, t: float | None = None) -> Estimate | None:
        """The belief at time t (default: the newest measurement), or None before the first pose."""
        state = self.state
        if state.x is None or state.p is None:
            return None
        x, p = state.x, state.p
        if t is not None and t > state.t:
            x, p = predict(x, p, t - state.t, self.params)
        else:
            t = state.t
        return Estimate(t, Pose2D(x[X], x[Y], x[YAW]), x[V], x[W], p)

    def filtered(self, t: float) -> Estimate | None:
        """The belief at time t from the measurements up to t alone: the state after the last
        one at or before t (late ones in their place), carried to t. None before the first pose
        or when t is older than the replay history."""
        index = bisect.bisect_right(self._events, t, key=_event_time)
        if not index and t < self._base.t:
            return None
        state = self._events[index - 1].after if index else self._base
        if state.x is None or state.p is None:
            return None
        x, p = predict(state.x, state.p, t - state.t, self.params)
        return Estimate(t, Pose2D(x[X], x[Y], x[YAW]), x[V], x[W], p)

    def _count(self, verdict: Verdict) -> Verdict:
        self.counts[verdict] += 1
        return verdict

    def _insert(self, t: float, kind: str, z: tuple[float, ...]) -> Verdict:
        """Insert a measurement at its time and replay everything after it."""
        newest = self.state.t
        if t < newest - self.params.history_s or t < self._base.t:
            return self._count(Verdict.TOO_OLD)
        index = bisect.bisect_right(self._events, t, key=_event_time)
        event = _Event(t, kind, z, self._base)
        self._events.insert(index, event)
        state = self._events[index - 1].after if index else self._base
        for later in self._events[index:]:
            later.after, later.verdict = self._apply(state, later)
            state = later.after
        self._trim()
        return self._count(event.verdict)

    def _trim(self) -> None:
        """Forget events older than the replay history (keeping the state they led to)."""
        horizon = self.state.t - self.params.history_s
        drop = 0
        while drop < len(self._events) - 1 and self._events[drop].t < horizon:
            drop += 1
        if drop:
            self._base = self._events[drop - 1].after
            del self._events[:drop]

    def _apply(self, state: _State, event: _Event) -> tuple[_State, Verdict]:
        """The state after `event` and what happened to it."""
        t, streak = event.t, state.outlier_streak
        camera_t, odometry_t = state.last_camera_t, state.last_odometry_t
        if event.kind == "odometry":
            if state.x is None or state.p is None:
                return _State(t, None, None, streak, camera_t, t), Verdict.IGNORED
            x, p = predict(state.x, state.p, t - state.t, self.params)
            v, w = event.z
            x, p = drive(x, p, v, w, self._r_v, self._r_w)
            return _State(t, x, p, streak, camera_t, t), Verdict.ACCEPTED
        z_x, z_y, z_yaw, sigma_xy, sigma_yaw = event.z
        z = (z_x, z_y, z_yaw)
        if state.x is None or state.p is None:
            return self._anchor(state, t, z), Verdict.INITIALISED
        x, p = predict(state.x, state.p, t - state.t, self.params)
        r_xy, r_yaw = self._camera_xy2 + sigma_xy**2, self._camera_yaw2 + sigma_yaw**2
        distance2, corrected, p_corrected = correct(x, p, z, r_xy, r_yaw)
        if distance2 > self._gate2:
            if streak + 1 >= self.params.reacquire_after:
                # Consistently elsewhere (picked up, long occlusion with slipping wheels): trust it.
                return self._anchor(state, t, z, x[V], x[W]), Verdict.REACQUIRED
            return _State(t, x, p, streak + 1, camera_t, odometry_t), Verdict.REJECTED
        return _State(t, corrected, p_corrected, 0, t, odometry_t), Verdict.ACCEPTED

    def _anchor(
        self, state: _State, t: float, z: tuple[float, float, float], v: float = 0.0, w: float = 0.0
    ) -> _State:
        """Start the track at camera pose z (keeping known body speeds)."""
        xy2, yaw2 = self._camera_xy2, self._camera_yaw2
        x = (z[0], z[1], wrap_angle(z[2]), v, w)
        # The pose as the camera's noise knows it, speeds barely known (0.5 m/s, 2 rad/s).
        p = _symmetric(
            xy2, 0.0, 0.0, 0.0, 0.0,
            xy2, 0.0, 0.0, 0.0,
            yaw2, 0.0, 0.0,
            0.5**2, 0.0,
            2.0**2,
        )  # fmt: skip
        return _State(t, x, p, 0, t, state.last_odometry_t)


_event_time = attrgetter("t")


def _symmetric(
    p00: float, p01: float, p02: float, p03: float, p04: float,
    p11: float, p12: float, p13: float, p14: float,
    p22: float, p23: float, p24: float,
    p33: float, p34: float,
    p44: float,
) -> Matrix5:  # fmt: skip
    """The symmetric 5x5 matrix of this upper triangle."""
    return (
        (p00, p01, p02, p03, p04),
        (p01, p11, p12, p13, p14),
        (p02, p12, p22, p23, p24),
        (p03, p13, p23, p33, p34),
        (p04, p14, p24, p34, p44),
    )


# The filter's arithmetic is written out on plain floats: on 5x5 matrices numpy's per-call cost
# (about a microsecond an operation, a dozen operations a step) was most of a camera pose's
# time in the tracker, and the structure (F the identity but for seven entries, H = [I3 0])
# leaves a fraction of a full product's multiplications.


def predict(x: Vector5, p: Matrix5, dt: float, params: EkfParams) -> tuple[Vector5, Matrix5]:
    """Unicycle motion over dt (midpoint heading) and its linearised covariance F P F' + Q."""
    if dt <= 0:
        return x, p
    px, py, yaw, v, w = x
    mid = yaw + 0.5 * w * dt
    c, s = math.cos(mid), math.sin(mid)
    out = (px + v * dt * c, py + v * dt * s, wrap_angle(yaw + w * dt), v, w)
    # F's rows: x and y move with yaw, v and w; yaw with w; v and w stay.
    f02, f03, f04 = -v * dt * s, dt * c, -0.5 * v * dt * dt * s
    f12, f13, f14 = v * dt * c, dt * s, 0.5 * v * dt * dt * c
    (
        (p00, p01, p02, p03, p04),
        (_, p11, p12, p13, p14),
        (_, _, p22, p23, p24),
        (_, _, _, p33, p34),
        (_, _, _, _, p44),
    ) = p
    # A = F P, the rows that differ from P's (and of row 1 and 2 only what F' then needs).
    a00 = p00 + f02 * p02 + f03 * p03 + f04 * p04
    a01 = p01 + f02 * p12 + f03 * p13 + f04 * p14
    a02 = p02 + f02 * p22 + f03 * p23 + f04 * p24
    a03 = p03 + f02 * p23 + f03 * p33 + f04 * p34
    a04 = p04 + f02 * p24 + f03 * p34 + f04 * p44
    a11 = p11 + f12 * p12 + f13 * p13 + f14 * p14
    a12 = p12 + f12 * p22 + f13 * p23 + f14 * p24
    a13 = p13 + f12 * p23 + f13 * p33 + f14 * p34
    a14 = p14 + f12 * p24 + f13 * p34 + f14 * p44
    a22, a23, a24 = p22 + dt * p24, p23 + dt * p34, p24 + dt * p44
    # Slip diffuses the pose; white acceleration noise on v and w reaches position and yaw
    # within the same step (the dt^3/3 and dt^2/2 terms), not only one step later.
    qa, qw = params.accel_sigma**2, params.yaw_accel_sigma**2
    slip_xy, slip_yaw = params.slip_sigma_xy**2 * dt, params.slip_sigma_yaw**2 * dt
    qa3, qa2 = qa * dt**3 / 3, qa * dt**2 / 2
    qw3, qw2 = qw * dt**3 / 3, qw * dt**2 / 2
    # A F' + Q.
    return out, _symmetric(
        a00 + f02 * a02 + f03 * a03 + f04 * a04 + (slip_xy + qa3 * (c * c)),
        a01 + f12 * a02 + f13 * a03 + f14 * a04 + qa3 * (c * s),
        a02 + dt * a04,
        a03 + qa2 * c,
        a04,
        a11 + f12 * a12 + f13 * a13 + f14 * a14 + (slip_xy + qa3 * (s * s)),
        a12 + dt * a14,
        a13 + qa2 * s,
        a14,
        a22 + dt * a24 + (slip_yaw + qw3),
        a23,
        a24 + qw2,
        p33 + qa * dt,
        p34,
        p44 + qw * dt,
    )


def drive(
    x: Vector5, p: Matrix5, v: float, w: float, r_v: float, r_w: float
) -> tuple[Vector5, Matrix5]:
    """Wheel odometry as the motion input: (v, w) from now on are the measured ones, with
    variances r_v and r_w and no correlation with the pose.

    Taken as an input, not a correction of the past: a speed step between two samples must
    not rewrite the heading already travelled (which an update through the yaw-w
    correlation would do), it only changes how the robot moves from here.
    """
    (p00, p01, p02, _, _), (_, p11, p12, _, _), (_, _, p22, _, _), _, _ = p
    return (x[X], x[Y], x[YAW], v, w), _symmetric(
        p00, p01, p02, 0.0, 0.0, p11, p12, 0.0, 0.0, p22, 0.0, 0.0, r_v, 0.0, r_w
    )


def correct(
    x: Vector5, p: Matrix5, z: tuple[float, float, float], r_xy: float, r_yaw: float
) -> tuple[float, Vector5, Matrix5]:
    """A camera pose z with noise variances r_xy (x and y) and r_yaw: its squared Mahalanobis
    distance from the belief, and the belief updated with it (Kalman, in Joseph form).

    The camera measures the pose itself (H = [I3 0]), so S = P[:3, :3] + R and the gain is
    K = P[:, :3] S^-1; one inverse of S serves the distance and the gain.
    """
    (
        (p00, p01, p02, p03, p04),
        (_, p11, p12, p13, p14),
        (_, _, p22, p23, p24),
        (_, _, _, p33, p34),
        (_, _, _, _, p44),
    ) = p
    y0, y1, y2 = z[0] - x[X], z[1] - x[Y], wrap_angle(z[2] - x[YAW])
    s00, s01, s02, s11, s12, s22 = p00 + r_xy, p01, p02, p11 + r_xy, p12, p22 + r_yaw
    # S^-1 from S's cofactors: S is symmetric positive definite and well conditioned (R alone
    # bounds it from below), so this is as exact as a pivoted solve.
    c00, c01, c02 = s11 * s22 - s12 * s12, s02 * s12 - s01 * s22, s01 * s12 - s02 * s11
    c11, c12, c22 = s00 * s22 - s02 * s02, s01 * s02 - s00 * s12, s00 * s11 - s01 * s01
    det = s00 * c00 + s01 * c01 + s02 * c02
    i00, i01, i02, i11, i12, i22 = c00 / det, c01 / det, c02 / det, c11 / det, c12 / det, c22 / det
    u0 = i00 * y0 + i01 * y1 + i02 * y2
    u1 = i01 * y0 + i11 * y1 + i12 * y2
    u2 = i02 * y0 + i12 * y1 + i22 * y2
    distance2 = y0 * u0 + y1 * u1 + y2 * u2
    # K = P[:, :3] S^-1, a row per state variable (row i of P[:, :3] is (pi0, pi1, pi2)).
    k00 = p00 * i00 + p01 * i01 + p02 * i02
    k01 = p00 * i01 + p01 * i11 + p02 * i12
    k02 = p00 * i02 + p01 * i12 + p02 * i22
    k10 = p01 * i00 + p11 * i01 + p12 * i02
    k11 = p01 * i01 + p11 * i11 + p12 * i12
    k12 = p01 * i02 + p11 * i12 + p12 * i22
    k20 = p02 * i00 + p12 * i01 + p22 * i02
    k21 = p02 * i01 + p12 * i11 + p22 * i12
    k22 = p02 * i02 + p12 * i12 + p22 * i22
    k30 = p03 * i00 + p13 * i01 + p23 * i02
    k31 = p03 * i01 + p13 * i11 + p23 * i12
    k32 = p03 * i02 + p13 * i12 + p23 * i22
    k40 = p04 * i00 + p14 * i01 + p24 * i02
    k41 = p04 * i01 + p14 * i11 + p24 * i12
    k42 = p04 * i02 + p14 * i12 + p24 * i22
    out = (
        x[X] + (k00 * y0 + k01 * y1 + k02 * y2),
        x[Y] + (k10 * y0 + k11 * y1 + k12 * y2),
        wrap_angle(x[YAW] + (k20 * y0 + k21 * y1 + k22 * y2)),
        x[V] + (k30 * y0 + k31 * y1 + k32 * y2),
        x[W] + (k40 * y0 + k41 * y1 + k42 * y2),
    )
    # Joseph form A P A' + K R K' with A = I - K H, which stays symmetric positive definite: a
    # sum of two such terms, where P - K H P would subtract nearly equal numbers (P's yaw
    # variance after a reacquisition, say, is a thousand times what one camera pose leaves).
    # With H = [I3 0], A is the identity but for its first three columns: G = I3 - K[:3] on
    # top, -K[3:] below.
    g00, g01, g02 = 1.0 - k00, -k01, -k02
    g10, g11, g12 = -k10, 1.0 - k11, -k12
    g20, g21, g22 = -k20, -k21, 1.0 - k22
    # M = A P: rows 0-2 are G P[:3, :], rows 3-4 P[3:, :] - K[3:] P[:3, :].
    m00 = g00 * p00 + g01 * p01 + g02 * p02
    m01 = g00 * p01 + g01 * p11 + g02 * p12
    m02 = g00 * p02 + g01 * p12 + g02 * p22
    m03 = g00 * p03 + g01 * p13 + g02 * p23
    m04 = g00 * p04 + g01 * p14 + g02 * p24
    m10 = g10 * p00 + g11 * p01 + g12 * p02
    m11 = g10 * p01 + g11 * p11 + g12 * p12
    m12 = g10 * p02 + g11 * p12 + g12 * p22
    m13 = g10 * p03 + g11 * p13 + g12 * p23
    m14 = g10 * p04 + g11 * p14 + g12 * p24
    m20 = g20 * p00 + g21 * p01 + g22 * p02
    m21 = g20 * p01 + g21 * p11 + g22 * p12
    m22 = g20 * p02 + g21 * p12 + g22 * p22
    m23 = g20 * p03 + g21 * p13 + g22 * p23
    m24 = g20 * p04 + g21 * p14 + g22 * p24
    m30 = p03 - (k30 * p00 + k31 * p01 + k32 * p02)
    m31 = p13 - (k30 * p01 + k31 * p11 + k32 * p12)
    m32 = p23 - (k30 * p02 + k31 * p12 + k32 * p22)
    m33 = p33 - (k30 * p03 + k31 * p13 + k32 * p23)
    m34 = p34 - (k30 * p04 + k31 * p14 + k32 * p24)
    m40 = p04 - (k40 * p00 + k41 * p01 + k42 * p02)
    m41 = p14 - (k40 * p01 + k41 * p11 + k42 * p12)
    m42 = p24 - (k40 * p02 + k41 * p12 + k42 * p22)
    m44 = p44 - (k40 * p04 + k41 * p14 + k42 * p24)
    # K R K' (R diagonal), then M A' + K R K', the upper triangles.
    r00 = r_xy * (k00 * k00 + k01 * k01) + r_yaw * (k02 * k02)
    r01 = r_xy * (k00 * k10 + k01 * k11) + r_yaw * (k02 * k12)
    r02 = r_xy * (k00 * k20 + k01 * k21) + r_yaw * (k02 * k22)
    r03 = r_xy * (k00 * k30 + k01 * k31) + r_yaw * (k02 * k32)
    r04 = r_xy * (k00 * k40 + k01 * k41) + r_yaw * (k02 * k42)
    r11 = r_xy * (k10 * k10 + k11 * k11) + r_yaw * (k12 * k12)
    r12 = r_xy * (k10 * k20 + k11 * k21) + r_yaw * (k12 * k22)
    r13 = r_xy * (k10 * k30 + k11 * k31) + r_yaw * (k12 * k32)
    r14 = r_xy * (k10 * k40 + k11 * k41) + r_yaw * (k12 * k42)
    r22 = r_xy * (k20 * k20 + k21 * k21) + r_yaw * (k22 * k22)
    r23 = r_xy * (k20 * k30 + k21 * k31) + r_yaw * (k22 * k32)
    r24 = r_xy * (k20 * k40 + k21 * k41) + r_yaw * (k22 * k42)
    r33 = r_xy * (k30 * k30 + k31 * k31) + r_yaw * (k32 * k32)
    r34 = r_xy * (k30 * k40 + k31 * k41) + r_yaw * (k32 * k42)
    r44 = r_xy * (k40 * k40 + k41 * k41) + r_yaw * (k42 * k42)
    n00 = m00 * g00 + m01 * g01 + m02 * g02 + r00
    n01 = m00 * g10 + m01 * g11 + m02 * g12 + r01
    n02 = m00 * g20 + m01 * g21 + m02 * g22 + r02
    n03 = m03 - (m00 * k30 + m01 * k31 + m02 * k32) + r03
    n04 = m04 - (m00 * k40 + m01 * k41 + m02 * k42) + r04
    n11 = m10 * g10 + m11 * g11 + m12 * g12 + r11
    n12 = m10 * g20 + m11 * g21 + m12 * g22 + r12
    n13 = m13 - (m10 * k30 + m11 * k31 + m12 * k32) + r13
    n14 = m14 - (m10 * k40 + m11 * k41 + m12 * k42) + r14
    n22 = m20 * g20 + m21 * g21 + m22 * g22 + r22
    n23 = m23 - (m20 * k30 + m21 * k31 + m22 * k32) + r23
    n24 = m24 - (m20 * k40 + m21 * k41 + m22 * k42) + r24
    n33 = m33 - (m30 * k30 + m31 * k31 + m32 * k32) + r33
    n34 = m34 - (m30 * k40 + m31 * k41 + m32 * k42) + r34
    n44 = m44 - (m40 * k40 + m41 * k41 + m42 * k42) + r44
    p_new = _symmetric(n00, n01, n02, n03, n04, n11, n12, n13, n14, n22, n23, n24, n33, n34, n44)
    return distance2, out, p_new
