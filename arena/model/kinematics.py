"""Differential-drive kinematics: wheel speeds to body speeds and unicycle motion."""

from __future__ import annotations

import math

from arena.model.types import Pose2D, wrap_angle


def body_speeds(
    omega_left: float, omega_right: float, wheel_radius: float, wheel_distance: float
) -> tuple[float, float]:
    """(v, w) of a differential drive: v = r/2 (wR + wL), w = r/L (wR - wL)."""
    v = wheel_radius / 2.0 * (omega_right + omega_left)
    w = wheel_radius / wheel_distance * (omega_right - omega_left)
    return v, w


def wheel_speeds(
    v: float, w: float, wheel_radius: float, wheel_distance: float
) -> tuple[float, float]:
    """(omega_left, omega_right) that drive at body speeds (v, w); the inverse of body_speeds."""
    omega_right = (v + w * wheel_distance / 2.0) / wheel_radius
    omega_left = (v - w * wheel_distance / 2.0) / wheel_radius
    return omega_left, omega_right


def move(pose: Pose2D, v: float, w: float, dt: float) -> Pose2D:
    """The pose after driving at constant (v, w) for dt seconds, exactly along the arc."""
    turn = w * dt
    if abs(turn) < 1e-9:
        dx = v * dt * math.cos(pose.yaw)
        dy = v * dt * math.sin(pose.yaw)
    else:
        radius = v / w
        dx = radius * (math.sin(pose.yaw + turn) - math.sin(pose.yaw))
        dy = -radius * (math.cos(pose.yaw + turn) - math.cos(pose.yaw))
    return Pose2D(pose.x + dx, pose.y + dy, wrap_angle(pose.yaw + turn))
