"""Encoder noise and wheel slip for the simulated robot, over the shared unicycle model."""

from __future__ import annotations

import random
from dataclasses import dataclass

from arena.model.kinematics import body_speeds, move
from arena.model.types import Pose2D


@dataclass(frozen=True)
class DriveModel:
    """Geometry and imperfections of a simulated two-wheeled robot."""

    wheel_radius_m: float = 0.0275
    wheel_distance_m: float = 0.114
    encoder_noise: float = 0.02  # std of the reported wheel speed, as a fraction of it
    slip: float = 0.03  # mean fraction of wheel travel lost on the floor
    max_wheel_speed_rad_s: float = 20.0
    max_wheel_accel_rad_s2: float = 80.0  # how fast a wheel can change speed (the motor's torque)


@dataclass(frozen=True)
class WheelReading:
    """What the encoders report (rad/s)."""

    omega_left: float
    omega_right: float


def step(
    pose: Pose2D,
    omega_left: float,
    omega_right: float,
    dt: float,
    model: DriveModel,
    rng: random.Random,
) -> Pose2D:
    """The true pose after `dt` s of wheel speeds. The floor sees the wheels' turn minus the
    slip, so odometry integrated from the readings drifts from it, as on a real robot."""
    top = model.max_wheel_speed_rad_s
    omega_left = max(-top, min(top, omega_left))
    omega_right = max(-top, min(top, omega_right))
    floor_left = omega_left * (1.0 - _slip(model.slip, rng))
    floor_right = omega_right * (1.0 - _slip(model.slip, rng))
    v, w = body_speeds(floor_left, floor_right, model.wheel_radius_m, model.wheel_distance_m)
    return move(pose, v, w, dt)


def read_wheels(
    omega_left: float, omega_right: float, model: DriveModel, rng: random.Random
) -> WheelReading:
    """What the encoders say of wheels turning at these speeds now (a tacho's speed, as an
    EV3's motors report it), with their noise; they measure the wheels, not the floor."""
    return WheelReading(
        omega_left=omega_left * (1.0 + rng.gauss(0.0, model.encoder_noise)),
        omega_right=omega_right * (1.0 + rng.gauss(0.0, model.encoder_noise)),
    )


def ramp(current: float, target: float, dt: float, model: DriveModel) -> float:
    """The wheel speed after `dt` s of accelerating from `current` toward `target`."""
    top = model.max_wheel_speed_rad_s
    target = max(-top, min(top, target))
    most = model.max_wheel_accel_rad_s2 * max(0.0, dt)
    return current + max(-most, min(most, target - current))


def _slip(mean: float, rng: random.Random) -> float:
    """Draw a wheel's slip fraction around `mean`, clamped to [0, 0.9]; 0 if mean is 0."""
    if mean <= 0.0:
        return 0.0
    return min(0.9, max(0.0, rng.gauss(mean, mean / 2.0)))
