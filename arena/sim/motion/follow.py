"""Simulated path following: differential-drive robots with wheel noise and slip, a camera that
reports poses late and noisy, commands that act late; one seeded run, in simulated time."""

from __future__ import annotations

import math
import random
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from arena.model.barrier import Certificate
from arena.model.drawing import Job, Reservation, may_start
from arena.model.follow import Follower, Latency, plan, remember, sent
from arena.model.kinematics import body_speeds
from arena.model.paths import Point
from arena.model.pursuit import Command, Controller, Limits, limit_wheels, start_path
from arena.model.seed_steering import (
    SeedController,
    WaypointState,
    advance_waypoint,
    resample,
)
from arena.model.types import Pose2D
from arena_robot_clients.sim.physics import DriveModel, step


@dataclass(frozen=True)
class SimSettings:
    """The simulated robot, camera and link."""

    model: DriveModel = field(default_factory=DriveModel)
    latency: Latency = field(default_factory=Latency)
    physics_dt_s: float = 0.002
    control_hz: float = 20.0
    camera_hz: float = 30.0
    pose_noise_m: float = 0.0007
    pose_noise_rad: float = 0.004
    wheel_noise: float = 0.02  # std of the applied wheel speed, as a fraction of it
    wheel_bias: float = 0.02  # the right wheel turns this much faster than told, the left slower
    max_time_s: float = 120.0


class Driver:
    """Something that turns a late pose into a wanted (v, omega) each control tick."""

    done: bool
    pen_down: bool = False

    def want(self, pose: Pose2D, pose_t: float, now: float) -> tuple[Pose2D, tuple[float, float]]:
        """(the pose it steers from, wanted (v, omega))."""
        raise NotImplementedError

    def sent(self, v: float, omega: float, now: float) -> None:
        """Told what was actually sent."""


class PursuitDriver(Driver):
    """Our controller with latency compensation, following one path."""

    def __init__(
        self, controller: Controller, points: Sequence[Point], latency: Latency, limits: Limits
    ) -> None:
        """Follow `points` with `controller`."""
        self.controller = controller
        self.latency = latency
        self.limits = limits
        self.follower = Follower(start_path(points))

    @property
    def done(self) -> bool:  # type: ignore[override]
        """Whether the path's end was reached."""
        return self.follower.path.done

    def want(self, pose: Pose2D, pose_t: float, now: float) -> tuple[Pose2D, tuple[float, float]]:
        """Predict, advance, steer."""
        self.follower, predicted, command = plan(
            self.follower, self.controller, pose, pose_t, now, self.latency, self.limits
        )
        return predicted, command

    def sent(self, v: float, omega: float, now: float) -> None:
        """Remember the command for the next prediction."""
        self.follower = sent(self.follower, v, omega, now, self.latency)


class SeedDriver(Driver):
    """The seed's corner-distance steering toward waypoints 1 cm apart, from the late pose."""

    def __init__(self, controller: SeedController, points: Sequence[Point]) -> None:
        """Drive through `points` resampled every centimetre."""
        self.controller = controller
        self.state = WaypointState(resample(points, 0.01)[1:])

    @property
    def done(self) -> bool:  # type: ignore[override]
        """Whether the last waypoint was reached."""
        return self.state.done

    def want(self, pose: Pose2D, pose_t: float, now: float) -> tuple[Pose2D, tuple[float, float]]:
        """Advance the waypoint and steer."""
        self.state = advance_waypoint(self.state, pose)
        return pose, self.controller(pose, self.state)


class PlanDriver(Driver):
    """Our controller through a drawing plan: each job followed in turn, pen down on strokes.

    Robots sharing a floor (`floor`) reserve the path of the job they drive; a robot starts its
    next job only when that path keeps `safety_m` from every other robot's reservation, else it
    waits with the pen up. A waiting robot does not wait for a waiting robot listed after it, so two
    never wait for each other (the barrier certificate keeps them apart then)."""

    def __init__(
        self,
        controller: Controller,
        jobs: Sequence[Job],
        latency: Latency,
        limits: Limits,
        floor: list[PlanDriver] | None = None,
        safety_m: float = 0.0,
    ) -> None:
        """Drive `jobs` in order."""
        self.controller = controller
        self.latency = latency
        self.limits = limits
        self.jobs = list(jobs)
        self.index = 0
        self.floor = floor if floor is not None else [self]
        self.safety_m = safety_m
        self.follower: Follower | None = None
        self.history: tuple[Command, ...] = ()
        self.position: Point | None = None
        self.waited_s = 0.0
        self._last_now: float | None = None

    @property
    def done(self) -> bool:  # type: ignore[override]
        """Whether every job is driven."""
        return self.index >= len(self.jobs)

    @property
    def pen_down(self) -> bool:  # type: ignore[override]
        """Whether a stroke is being drawn."""
        return self.follower is not None and self.jobs[self.index].pen_down

    def reservation(self) -> Reservation:
        """The floor this robot claims: its position and the path of the job it drives."""
        driving = self.follower is not None and not self.done
        path = self.jobs[self.index].points if driving else ()
        return Reservation(self.floor.index(self), self.position, path)

    def want(self, pose: Pose2D, pose_t: float, now: float) -> tuple[Pose2D, tuple[float, float]]:
        """Steer along the current job; move to the next when it is done and the way is clear."""
        self.position = (pose.x, pose.y)
        since, self._last_now = self._last_now, now
        while not self.done:
            if self.follower is None:
                if not self._clear():
                    self.waited_s += now - (since if since is not None else now)
                    return pose, (0.0, 0.0)
                path = start_path(self.jobs[self.index].points)
                self.follower = Follower(path, self.history)
            follower, predicted, command = plan(
                self.follower, self.controller, pose, pose_t, now, self.latency, self.limits
            )
            if not follower.path.done:
                self.follower = follower
                return predicted, command
            self.history = follower.history
            self.follower = None
            self.index += 1
        return pose, (0.0, 0.0)

    def _clear(self) -> bool:
        """Whether the next job's path keeps the safety distance from the others' reservations."""
        others = [d.reservation() for d in self.floor if d is not self]
        return may_start(self.jobs[self.index].points, self.reservation(), others, self.safety_m)

    def sent(self, v: float, omega: float, now: float) -> None:
        """Remember the command for the next prediction."""
        if self.follower is not None:
            self.follower = sent(self.follower, v, omega, now, self.latency)
        else:
            self.history = remember(self.history, v, omega, now, self.latency)


@dataclass
class Trace:
    """What one robot did: true poses over time, and the commands sent."""

    t: list[float] = field(default_factory=list)
    poses: list[Pose2D] = field(default_factory=list)
    pens: list[bool] = field(default_factory=list)
    finished_at: float | None = None


def simulate(
    drivers: Sequence[Driver],
    starts: Sequence[Pose2D],
    settings: SimSettings,
    seed: int,
    certificate: Certificate | None = None,
    on_tick: Callable[[float, list[Pose2D]], None] | None = None,
) -> list[Trace]:
    """Run every driver from its start pose until all are done (or `max_time_s`); true poses are
    recorded every physics step."""
    rng = random.Random(seed)
    model, latency = settings.model, settings.latency
    poses = list(starts)
    traces = [Trace() for _ in drivers]
    wheels = [(0.0, 0.0) for _ in drivers]
    frames: deque[tuple[float, float, list[Pose2D]]] = deque()  # (arrives, captured, poses)
    pending: deque[tuple[float, int, tuple[float, float]]] = deque()  # (acts at, robot, wheels)
    seen: tuple[float, list[Pose2D]] | None = None
    next_frame = next_control = t = 0.0
    while t < settings.max_time_s:
        if t >= next_frame:
            noisy = [_noisy(p, settings, rng) for p in poses]
            frames.append((t + latency.pose_s, t, noisy))
            next_frame += 1.0 / settings.camera_hz
        while frames and frames[0][0] <= t:
            _, captured, measured = frames.popleft()
            seen = (captured, measured)
        if t >= next_control and seen is not None:
            next_control += 1.0 / settings.control_hz
            if all(d.done for d in drivers):
                break
            _control(drivers, seen, t, settings, certificate, pending)
        while pending and pending[0][0] <= t:
            _, index, command = pending.popleft()
            wheels[index] = command
        for i, (left, right) in enumerate(wheels):
            left *= 1.0 - settings.wheel_bias + rng.gauss(0.0, settings.wheel_noise)
            right *= 1.0 + settings.wheel_bias + rng.gauss(0.0, settings.wheel_noise)
            poses[i] = step(poses[i], left, right, settings.physics_dt_s, model, rng)
            traces[i].t.append(t)
            traces[i].poses.append(poses[i])
            traces[i].pens.append(drivers[i].pen_down)
            if drivers[i].done and traces[i].finished_at is None:
                traces[i].finished_at = t
        if on_tick is not None:
            on_tick(t, poses)
        t += settings.physics_dt_s
    return traces


def _control(
    drivers: Sequence[Driver],
    seen: tuple[float, list[Pose2D]],
    now: float,
    settings: SimSettings,
    certificate: Certificate | None,
    pending: deque[tuple[float, int, tuple[float, float]]],
) -> None:
    """One control tick: every driver's wish, made safe, limited to the wheels, queued late."""
    model = settings.model
    captured, measured = seen
    wished = [d.want(p, captured, now) for d, p in zip(drivers, measured, strict=True)]
    commands = [command for _, command in wished]
    if certificate is not None:
        weights = [10.0 if d.pen_down else 1.0 for d in drivers]
        commands = certificate([pose for pose, _ in wished], commands, weights)
    for i, (v, omega) in enumerate(commands):
        left, right = limit_wheels(
            v, omega, model.wheel_radius_m, model.wheel_distance_m, model.max_wheel_speed_rad_s
        )
        drivers[i].sent(
            *body_speeds(left, right, model.wheel_radius_m, model.wheel_distance_m), now
        )
        pending.append((now + settings.latency.command_s, i, (left, right)))


def _noisy(pose: Pose2D, settings: SimSettings, rng: random.Random) -> Pose2D:
    """A camera measurement of `pose`."""
    return Pose2D(
        pose.x + rng.gauss(0.0, settings.pose_noise_m),
        pose.y + rng.gauss(0.0, settings.pose_noise_m),
        math.remainder(pose.yaw + rng.gauss(0.0, settings.pose_noise_rad), 2 * math.pi),
    )


def cross_track(points: Sequence[Point], poses: Sequence[Pose2D]) -> tuple[float, float]:
    """(RMS, max) distance of the poses from the path (m)."""
    from arena.model.paths import polyline

    path = polyline(points)
    errors = [path.distance(p.x, p.y) for p in poses]
    rms = math.sqrt(sum(e * e for e in errors) / len(errors))
    return rms, max(errors)
