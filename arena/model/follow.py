"""One control cycle of a path follower, pure: predict the pose over the known latency, advance
the progress, ask the controller, remember the command. Shared by the server and the simulator."""

from __future__ import annotations

from dataclasses import dataclass, replace

from arena.model.pursuit import Command, Controller, Limits, PathState, advance, predict
from arena.model.types import Pose2D

HISTORY_S = 1.0  # commands older than this (before the latest pose) are forgotten


@dataclass(frozen=True)
class Latency:
    """Known delays: a pose is `pose_s` old when it arrives; a command acts `command_s` after it is
    sent."""

    pose_s: float = 0.06
    command_s: float = 0.05


@dataclass(frozen=True)
class Follower:
    """A robot's progress on its path and the commands it was sent (with their effect times)."""

    path: PathState
    history: tuple[Command, ...] = ()


def plan(
    follower: Follower,
    controller: Controller,
    pose: Pose2D,
    pose_t: float,
    now: float,
    latency: Latency,
    limits: Limits | None = None,
) -> tuple[Follower, Pose2D, tuple[float, float]]:
    """(follower with progress advanced, predicted pose, wanted (v, omega)) for a pose measured at
    `pose_t` (its capture time) and a command sent at `now`."""
    applies_at = now + latency.command_s
    predicted = predict(pose, pose_t, follower.history, applies_at)
    path = advance(follower.path, predicted, limits)
    command = controller(predicted, path)
    return replace(follower, path=path), predicted, command


def sent(follower: Follower, v: float, omega: float, now: float, latency: Latency) -> Follower:
    """The follower after (v, omega) was sent at `now` (as limited by safety and wheels)."""
    return replace(follower, history=remember(follower.history, v, omega, now, latency))


def remember(
    history: tuple[Command, ...], v: float, omega: float, now: float, latency: Latency
) -> tuple[Command, ...]:
    """The recent commands with (v, omega), sent at `now`, added and the old ones dropped."""
    keep_after = now - HISTORY_S
    recent = tuple(c for c in history if c.t >= keep_after)
    return (*recent, Command(now + latency.command_s, v, omega))
