"""Per-robot extended Kalman filter: unicycle state, wheel odometry and camera poses, replayable."""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from arena.model.kinematics import body_speeds
from arena.model.types import Pose2D, wrap_angle

X, Y, YAW, V, W = range(5)
_H_CAMERA = np.eye(3, 5)
_I5 = np.eye(5)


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


@dataclass(frozen=True, slots=True, eq=False)
class Estimate:
    """The filter's belief at one instant: pose, body speeds and covariance of (x, y, yaw, v, w)."""

    t: float
    pose: Pose2D
    v: float
    w: float
    covariance: np.ndarray


@dataclass(frozen=True, slots=True, eq=False)
class _State:
    """A snapshot the filter can be rewound to when a late measurement arrives."""

    t: float
    x: np.ndarray | None  # None until the first camera pose
    p: np.ndarray | None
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
        self._r_camera = np.diag(
            [params.camera_sigma_xy**2, params.camera_sigma_xy**2, params.camera_sigma_yaw**2]
        )
        # Independent wheel noise through v = r/2 (wR + wL), w = r/L (wR - wL).
        s2 = params.wheel_sigma**2
        self._r_odometry = np.diag(
            [2 * s2 * (wheel_radius / 2) ** 2, 2 * s2 * (wheel_radius / wheel_distance) ** 2]
        )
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
        values = (t, pose.x, pose.y, pose.yaw, sigma_xy, sigma_yaw)
        if not all(math.isfinite(v) for v in values) or sigma_xy < 0 or sigma_yaw < 0:
            return self._count(Verdict.IGNORED)
        return self._insert(t, "camera", (pose.x, pose.y, pose.yaw, sigma_xy, sigma_yaw))

    def add_odometry(self, t: float, omega_left: float, omega_right: float) -> Verdict:
        """Apply wheel speeds (rad/s) measured at time t."""
        if not all(math.isfinite(v) for v in (t, omega_left, omega_right)):
            return self._count(Verdict.IGNORED)
        v, w = body_speeds(omega_left, omega_right, self.wheel_radius, self.wheel_distance)
        return self._insert(t, "odometry", (v, w))

    def estimate(self, t: float | None = None) -> Estimate | None:
        """The belief at time t (default: the newest measurement), or None before the first pose."""
        state = self.state
        if state.x is None or state.p is None:
            return None
        x, p = state.x, state.p
        if t is not None and t > state.t:
            x, p = self._predict(x, p, t - state.t)
        else:
            t = state.t
        return Estimate(
            t, Pose2D(float(x[X]), float(x[Y]), float(x[YAW])), float(x[V]), float(x[W]), p.copy()
        )

    def filtered(self, t: float) -> Estimate | None:
        """The belief at time t from the measurements up to t alone: the state after the last
        one at or before t (late ones in their place), carried to t. None before the first pose
        or when t is older than the replay history."""
        index = bisect.bisect_right([e.t for e in self._events], t)
        if not index and t < self._base.t:
            return None
        state = self._events[index - 1].after if index else self._base
        if state.x is None or state.p is None:
            return None
        x, p = self._predict(state.x, state.p, t - state.t)
        return Estimate(
            t, Pose2D(float(x[X]), float(x[Y]), float(x[YAW])), float(x[V]), float(x[W]), p.copy()
        )

    def _count(self, verdict: Verdict) -> Verdict:
        self.counts[verdict] += 1
        return verdict

    def _insert(self, t: float, kind: str, z: tuple[float, ...]) -> Verdict:
        """Insert a measurement at its time and replay everything after it."""
        newest = self.state.t
        if t < newest - self.params.history_s or t < self._base.t:
            return self._count(Verdict.TOO_OLD)
        index = bisect.bisect_right([e.t for e in self._events], t)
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
        """The state after `event` and what happened to it; pure apart from numpy temporaries."""
        if event.kind == "odometry":
            if state.x is None or state.p is None:
                return replace(state, t=event.t, last_odometry_t=event.t), Verdict.IGNORED
            x, p = self._predict(state.x, state.p, event.t - state.t)
            x, p = self._drive(x, p, np.array(event.z))
            return replace(state, t=event.t, x=x, p=p, last_odometry_t=event.t), Verdict.ACCEPTED
        z = np.array(event.z[:3])
        if state.x is None or state.p is None:
            return self._anchor(state, event.t, z), Verdict.INITIALISED
        x, p = self._predict(state.x, state.p, event.t - state.t)
        innovation = z - x[:3]
        innovation[2] = wrap_angle(innovation[2])
        sigma_xy, sigma_yaw = event.z[3:]
        r = self._r_camera + np.diag([sigma_xy**2, sigma_xy**2, sigma_yaw**2])
        s = p[:3, :3] + r
        distance2 = float(innovation @ np.linalg.solve(s, innovation))
        if distance2 > self.params.gate_sigma**2:
            streak = state.outlier_streak + 1
            if streak >= self.params.reacquire_after:
                # Consistently elsewhere (picked up, long occlusion with slipping wheels): trust it.
                return self._anchor(state, event.t, z, x[3:]), Verdict.REACQUIRED
            return replace(state, t=event.t, x=x, p=p, outlier_streak=streak), Verdict.REJECTED
        x, p = self._update(x, p, z, _H_CAMERA, r, innovation)
        new = replace(state, t=event.t, x=x, p=p, outlier_streak=0, last_camera_t=event.t)
        return new, Verdict.ACCEPTED

    def _anchor(
        self, state: _State, t: float, z: np.ndarray, speeds: np.ndarray | None = None
    ) -> _State:
        """Start the track at camera pose z (keeping known body speeds)."""
        x = np.zeros(5)
        x[:3] = z
        x[YAW] = wrap_angle(x[YAW])
        if speeds is not None:
            x[3:] = speeds
        p = np.zeros((5, 5))
        p[:3, :3] = self._r_camera
        p[V, V], p[W, W] = 0.5**2, 2.0**2
        return replace(state, t=t, x=x, p=p, outlier_streak=0, last_camera_t=t)

    def _predict(self, x: np.ndarray, p: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Unicycle motion over dt (midpoint heading) and its linearised covariance."""
        if dt <= 0:
            return x, p
        v, w, yaw = x[V], x[W], x[YAW]
        mid = yaw + 0.5 * w * dt
        c, s = math.cos(mid), math.sin(mid)
        out = x.copy()
        out[X] += v * dt * c
        out[Y] += v * dt * s
        out[YAW] = wrap_angle(yaw + w * dt)
        # f and q written out whole: one array each rather than an identity copy, np.diag and
        # np.outer patched element by element (the same values, bit for bit, in half the time;
        # a camera pose replays its robot's later odometry, so this runs several times a pose).
        f = np.array(
            [
                [1.0, 0.0, -v * dt * s, dt * c, -0.5 * v * dt * dt * s],
                [0.0, 1.0, v * dt * c, dt * s, 0.5 * v * dt * dt * c],
                [0.0, 0.0, 1.0, 0.0, dt],
                [0.0, 0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 0.0, 1.0],
            ]
        )
        prm = self.params
        # Slip diffuses the pose; white acceleration noise on v and w reaches position and yaw
        # within the same step (the dt^3/3 and dt^2/2 terms), not only one step later.
        qa, qw = prm.accel_sigma**2, prm.yaw_accel_sigma**2
        slip_xy, slip_yaw = prm.slip_sigma_xy**2 * dt, prm.slip_sigma_yaw**2 * dt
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
        return out, f @ p @ f.T + q

    def _drive(
        self, x: np.ndarray, p: np.ndarray, speeds: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Wheel odometry as the motion input: (v, w) from now on are the measured ones.

        Taken as an input, not a correction of the past: a speed step between two samples must
        not rewrite the heading already travelled (which an update through the yaw-w
        correlation would do), it only changes how the robot moves from here.
        """
        out = x.copy()
        out[3:] = speeds
        p = p.copy()
        p[3:, :] = 0.0
        p[:, 3:] = 0.0
        p[3:, 3:] = self._r_odometry
        return out, p

    @staticmethod
    def _update(
        x: np.ndarray,
        p: np.ndarray,
        z: np.ndarray,
        h: np.ndarray,
        r: np.ndarray,
        innovation: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Linear Kalman update in Joseph form (stays symmetric positive definite)."""
        y = z - h @ x if innovation is None else innovation
        s = h @ p @ h.T + r
        k = np.linalg.solve(s, h @ p).T
        out = x + k @ y
        out[YAW] = wrap_angle(out[YAW])
        a = _I5 - k @ h
        return out, a @ p @ a.T + k @ r @ k.T
