"""Server-side path following for TCP robots: every cycle, at a fixed rate, read the tracked poses,
compute each robot's command (our controller, barrier certificate, wheel limits), send it.

A robot whose marker is lost lifts its pen and waits, and goes on when it is seen again; a robot
whose link is lost pauses the run for everyone. The operator starts, pauses and aborts.
"""

from __future__ import annotations

import asyncio
import itertools
import logging
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from enum import StrEnum
from typing import Any, Protocol

from arena.config import ArenaConfig, RobotConfig
from arena.missions.program import Program, Record, RobotProgram
from arena.model.barrier import make_unicycle_barrier
from arena.model.drawing import Reservation, may_start
from arena.model.follow import Follower, Latency, plan, remember, sent
from arena.model.kinematics import body_speeds
from arena.model.pursuit import Command, Limits, limit_wheels, make_pure_pursuit, start_path
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena.robots.state import LinkState
from arena.tasks import start_task, stop_tasks

_LOGGER = logging.getLogger(__name__)

PEN_SETTLE_S = 0.3  # a pen servo's time to move: the robot stands still meanwhile
CHECK_S = 0.2  # at a job's end the robot stands this long before its position is checked
ARRIVE_TOLERANCE_M = 0.006  # stopped further short of a job's end than this: drive the rest
MAX_RETRIES = 2
RESERVE_MARGIN_M = 0.05


class Robots(Protocol):
    """What the runner needs of the robot gateway."""

    def drive(self, robot: str, left: float, right: float, ttl_s: float = 0.3) -> int | None:
        """Send wheel speeds."""

    def stop_robot(self, robot: str) -> bool:
        """Stop one robot now."""

    def pen(self, robot: str, down: bool) -> bool:
        """Lower or lift the pen."""

    @property
    def links(self) -> dict[str, LinkState]:
        """Link state per robot."""


class RunState(StrEnum):
    """Where a run is."""

    IDLE = "idle"
    RUNNING = "running"
    PAUSED = "paused"
    DONE = "done"
    ABORTED = "aborted"


class RunError(ValueError):
    """An operator request that cannot be honoured now; the message says why."""


@dataclass
class _Robot:
    """One robot's run-time state."""

    program: RobotProgram
    config: RobotConfig
    job: int = 0
    follower: Follower | None = None
    history: tuple[Command, ...] = ()
    status: str = "starting"
    pen: bool = False
    settle_until: float = 0.0
    lost: bool = False
    position: tuple[float, float] | None = None
    check_at: float | None = None  # when to check where it stopped at the end of its job
    retries: int = 0
    camera_t: float = -math.inf  # time of the last camera-backed pose

    @property
    def done(self) -> bool:
        """Whether every job is driven."""
        return self.job >= len(self.program.jobs)

    @property
    def holding(self) -> bool:
        """Whether it has reached its start and waits there for the others."""
        hold = self.program.hold_after
        return (
            hold is not None and self.job > hold and self.job == hold + 1 and self.follower is None
        )


class MissionRunner:
    """Runs one program at a time over the gateway, from the poses `poses()` returns."""

    def __init__(
        self,
        config: ArenaConfig,
        robots: Robots,
        poses: Callable[[], Mapping[str, RobotPose]],
        start_gate: Callable[[frozenset[int]], bool] = lambda at_start: True,
        on_finish: Callable[[Record], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """A runner for `config`'s robots. `start_gate(agents at their start)` says whether the
        run may go (every other agent, e.g. on the microcontroller API, ready too); `on_finish`
        gets the record of each run that ends."""
        self.settings = config.missions
        self._configs = {r.name: r for r in config.robots}
        self._robots_api = robots
        self._poses = poses
        self._start_gate = start_gate
        self._on_finish = on_finish
        self._clock = clock
        self.limits = Limits(speed=self.settings.speed_m_s)
        self._controller = make_pure_pursuit(self.limits)
        self._latency = Latency(pose_s=0.0, command_s=self.settings.command_latency_s)
        self._barrier = make_unicycle_barrier(self.settings.safety_distance_m)
        self._period = 1.0 / self.settings.control_hz
        self.state = RunState.IDLE
        self.reason: str | None = None
        self.program: Program | None = None
        self.record: Record | None = None
        self.released_at: float | None = None
        self._robots: dict[str, _Robot] = {}
        self._task: asyncio.Task[None] | None = None
        self.overruns = 0

    # ----- operator ---------------------------------------------------------------------------

    def stop_robot(self, robot: str) -> bool:
        """Stop one robot now (the run, if any, goes on: see `abort`)."""
        return self._robots_api.stop_robot(robot)

    def active_robots(self) -> frozenset[str] | None:
        """The robots of the running or paused run, or None when nothing runs."""
        if self.state not in (RunState.RUNNING, RunState.PAUSED):
            return None
        return frozenset(self._robots)

    def connected(self) -> dict[str, tuple[float, float]]:
        """Position of every robot that is connected and tracked now (its pose not stale and at
        most `lost_after_s` old; the tracker bridges short camera gaps with odometry)."""
        links = self._robots_api.links
        now = self._clock()
        out: dict[str, tuple[float, float]] = {}
        for name, pose in self._poses().items():
            link = links.get(name)
            fresh = not pose.stale and now - pose.t <= self.settings.lost_after_s
            if link is not None and link.connected and fresh:
                out[name] = (pose.pose.x, pose.pose.y)
        return out

    def start(self, program: Program) -> None:
        """Start `program` (built from the robots' current positions) now."""
        if self.state in (RunState.RUNNING, RunState.PAUSED):
            raise RunError(f"a run is {self.state.value}: abort it first")
        if not program.robots:
            raise RunError("no connected robot that the camera sees is part of it")
        self.program = program
        now = self._clock()
        self.record = Record(program, now)
        self._robots = {p.robot: _Robot(p, self._configs[p.robot]) for p in program.robots}
        self.released_at = None if any(p.hold_after is not None for p in program.robots) else now
        self.state, self.reason = RunState.RUNNING, None
        self._ensure_task()

    def pause(self, reason: str = "paused by the operator") -> None:
        """Stop every robot of the run and lift the pens; `resume` goes on."""
        if self.state is not RunState.RUNNING:
            raise RunError(f"nothing is running (the run is {self.state.value})")
        self._halt(reason, RunState.PAUSED)

    def resume(self) -> None:
        """Go on after a pause (refused while a robot's link is still down)."""
        if self.state is not RunState.PAUSED:
            raise RunError(f"the run is {self.state.value}, not paused")
        down = self._links_down()
        if down:
            raise RunError(f"link to {', '.join(down)} is still down")
        self.state, self.reason = RunState.RUNNING, None
        for robot in self._robots.values():
            robot.settle_until = self._clock() + PEN_SETTLE_S

    def abort(self, reason: str = "aborted by the operator") -> None:
        """End the run now: robots stopped, pens up, the record kept."""
        if self.state not in (RunState.RUNNING, RunState.PAUSED):
            raise RunError(f"nothing to abort (the run is {self.state.value})")
        self._halt(reason, RunState.ABORTED)
        self._finish(RunState.ABORTED)

    async def close(self) -> None:
        """Stop the loop (robots stopped, pens up) for shutdown."""
        if self.state in (RunState.RUNNING, RunState.PAUSED):
            self._halt("server shutting down", RunState.ABORTED)
            self._finish(RunState.ABORTED)
        await stop_tasks(self._task)
        self._task = None

    # ----- the loop ---------------------------------------------------------------------------

    def _ensure_task(self) -> None:
        """Start the fixed-rate loop if it is not running."""
        if self._task is None or self._task.done():
            self._task = start_task(self._loop(), "mission runner")

    async def _loop(self) -> None:
        """Get poses -> compute -> send, every period, until the run ends."""
        next_at = self._clock()
        while self.state in (RunState.RUNNING, RunState.PAUSED):
            try:
                self.cycle()
            except Exception:  # one bad cycle must not leave robots driving
                _LOGGER.exception("mission cycle failed")
                self._halt("internal error: see the server log", RunState.PAUSED)
            next_at += self._period
            delay = next_at - self._clock()
            if delay < 0:
                self.overruns += 1
                next_at = self._clock()
                delay = 0.0
            await asyncio.sleep(delay)

    def cycle(self) -> None:
        """One control cycle (public for tests that step time by hand)."""
        if self.state is not RunState.RUNNING or self.record is None:
            return
        now = self._clock()
        down = self._links_down()
        if down:
            for name in down:
                self.record.error(now, name, "link lost: run paused")
            self._halt(f"link to {', '.join(down)} lost", RunState.PAUSED)
            return
        poses = self._poses()
        wished: list[tuple[_Robot, Pose2D, tuple[float, float]]] = []
        for robot in self._robots.values():
            pose = poses.get(robot.program.robot)
            wish = self._step(robot, pose, now)
            if wish is not None:
                wished.append((robot, *wish))
        self._release_if_ready(now)
        self._send(wished, now)
        if all(r.done for r in self._robots.values()):
            for robot in self._robots.values():
                self._set_pen(robot, False, now)
                self._robots_api.stop_robot(robot.program.robot)
            self.state = RunState.DONE
            self._finish(RunState.DONE)

    def _step(
        self, robot: _Robot, pose: RobotPose | None, now: float
    ) -> tuple[Pose2D, tuple[float, float]] | None:
        """One robot's wish this cycle: (pose it steers from, (v, omega)), or None to stand."""
        name = robot.program.robot
        record = self.record
        assert record is not None
        if pose is None or self._marker_lost(robot, pose, now):
            self._lost(robot, now)
            return None
        robot.position = (pose.pose.x, pose.pose.y)
        record.drove(name, now, pose.pose.x, pose.pose.y, robot.pen)
        if robot.lost:
            robot.lost = False
            robot.settle_until = now + PEN_SETTLE_S
        while not robot.done:
            job = robot.program.jobs[robot.job]
            if robot.check_at is not None:
                verdict = self._check_arrival(robot, job.points, pose.pose, now)
                if verdict == "hold":
                    return pose.pose, (0.0, 0.0)
                if verdict == "next":
                    continue
            if robot.follower is None and not self._begin(robot, job.points, now):
                return pose.pose, (0.0, 0.0)
            if self._set_pen(robot, job.pen_down, now) or now < robot.settle_until:
                robot.status = "pen moving"
                return pose.pose, (0.0, 0.0)
            return self._drive(robot, job.pen_down, pose, now)
        robot.status = "done"
        return pose.pose, (0.0, 0.0)

    def _begin(self, robot: _Robot, points: tuple[tuple[float, float], ...], now: float) -> bool:
        """Start the robot's next job unless it waits for the start or for the way to clear."""
        if robot.holding and self.released_at is None:
            robot.status = "at start, waiting for the others"
            return False
        if not self._clear(robot):
            robot.status = "waiting for the way to clear"
            self._set_pen(robot, False, now)
            return False
        robot.follower = Follower(start_path(points), robot.history)
        return True

    def _drive(
        self, robot: _Robot, pen_down: bool, pose: RobotPose, now: float
    ) -> tuple[Pose2D, tuple[float, float]]:
        """Steer along the current job (capped to its schedule); at its end, stand to be checked."""
        follower = robot.follower
        assert follower is not None
        if robot.program.schedule is not None and robot.job == len(robot.program.jobs) - 1:
            released = self.released_at if self.released_at is not None else now
            cap = robot.program.schedule.speed_cap(
                now - released, follower.path.travelled, self.limits.speed
            )
            follower = replace(follower, path=replace(follower.path, speed_cap=cap))
        follower, predicted, command = plan(
            follower, self._controller, pose.pose, pose.t, now, self._latency, self.limits
        )
        if not follower.path.done:
            robot.follower = follower
            robot.status = "drawing" if pen_down else "driving"
            return predicted, command
        robot.history, robot.follower = follower.history, None
        robot.check_at = now + CHECK_S  # stand still, then see where it really stopped
        robot.status = "checking its position"
        return pose.pose, (0.0, 0.0)

    def _check_arrival(
        self, robot: _Robot, points: tuple[tuple[float, float], ...], pose: Pose2D, now: float
    ) -> str:
        """At a job's end: `hold` while the robot stands to be checked; then `retry` (a follower
        drives the rest when it stopped short, e.g. after a late command) or `next` job."""
        assert robot.check_at is not None
        if now < robot.check_at:
            robot.status = "checking its position"
            return "hold"
        robot.check_at = None
        here = (pose.x, pose.y)
        if _short_of_end(points, here) > ARRIVE_TOLERANCE_M and robot.retries < MAX_RETRIES:
            robot.retries += 1
            robot.follower = Follower(start_path([here, points[-1]]), robot.history)
            return "retry"
        robot.retries = 0
        robot.job += 1
        return "next"

    def _marker_lost(self, robot: _Robot, pose: RobotPose, now: float) -> bool:
        """Whether the robot's pose is too old to steer by (and when the camera last saw it)."""
        if self._seen(pose, now):
            robot.camera_t = max(robot.camera_t, pose.t)
        # The tracker bridges short camera gaps with odometry: steer on through them, and count
        # the marker lost only after `lost_after_s` without a camera-backed pose.
        gap = now - robot.camera_t
        return pose.stale or gap > self.settings.lost_after_s

    def _lost(self, robot: _Robot, now: float) -> None:
        """The robot's marker is not seen: the first time, stop it and lift its pen."""
        if not robot.lost and not robot.done:
            robot.lost = True
            assert self.record is not None
            self.record.error(now, robot.program.robot, "marker lost: pen up, waiting")
            self._robots_api.stop_robot(robot.program.robot)
            self._set_pen(robot, False, now)
        robot.status = "marker lost"

    def _send(self, wished: list[tuple[_Robot, Pose2D, tuple[float, float]]], now: float) -> None:
        """Make the wishes safe together, limit them to the wheels and send them."""
        if not wished:
            return
        weights = [10.0 if r.pen else 1.0 for r, _, _ in wished]
        safe = self._barrier([p for _, p, _ in wished], [c for _, _, c in wished], weights)
        for (robot, _, _), (v, omega) in zip(wished, safe, strict=True):
            c = robot.config
            left, right = limit_wheels(
                v, omega, c.wheel_radius_m, c.wheel_distance_m, c.max_wheel_speed_rad_s
            )
            v, omega = body_speeds(left, right, c.wheel_radius_m, c.wheel_distance_m)
            if robot.follower is not None:
                robot.follower = sent(robot.follower, v, omega, now, self._latency)
            else:
                robot.history = remember(robot.history, v, omega, now, self._latency)
            self._robots_api.drive(robot.program.robot, left, right, ttl_s=3 * self._period)

    def _clear(self, robot: _Robot) -> bool:
        """Whether the robot's next job keeps the safety distance from the others' claims."""
        order = list(self._robots)
        claims = [_reservation(r, order.index(n)) for n, r in self._robots.items()]
        me = claims[order.index(robot.program.robot)]
        keep = self.settings.safety_distance_m + RESERVE_MARGIN_M
        return may_start(robot.program.jobs[robot.job].points, me, claims, keep)

    def _release_if_ready(self, now: float) -> None:
        """Start the schedule once every robot is at its start and every micro agent ready."""
        if self.released_at is not None:
            return
        if not all(r.holding or r.done for r in self._robots.values()):
            return
        if self._start_gate(frozenset(r.config.agent_id for r in self._robots.values())):
            self.released_at = now

    def _set_pen(self, robot: _Robot, down: bool, now: float) -> bool:
        """Move the pen if it is not there yet; True when it was moved (the robot then waits)."""
        if robot.pen == down:
            return False
        robot.pen = down
        robot.settle_until = now + PEN_SETTLE_S
        self._robots_api.pen(robot.program.robot, down)
        return True

    def _seen(self, pose: RobotPose, now: float) -> bool:
        """Whether a tracked pose comes from the camera recently enough to steer by."""
        if pose.stale or pose.source is PoseSource.ODOMETRY:
            return False
        return now - pose.t <= self.settings.lost_after_s

    def _links_down(self) -> list[str]:
        links = self._robots_api.links
        return [n for n in self._robots if not (links.get(n) and links[n].connected)]

    def _halt(self, reason: str, state: RunState) -> None:
        """Stop every robot of the run and lift the pens."""
        now = self._clock()
        for robot in self._robots.values():
            self._robots_api.stop_robot(robot.program.robot)
            self._set_pen(robot, False, now)
        self.state, self.reason = state, reason

    def _finish(self, outcome: RunState) -> None:
        """Close the record and hand it on."""
        if self.record is not None and self.record.ended_at is None:
            self.record.ended_at = self._clock()
            self.record.outcome = outcome.value
            if self._on_finish is not None:
                self._on_finish(self.record)

    # ----- progress ---------------------------------------------------------------------------

    def progress(self) -> dict[str, Any]:
        """The run as the operator sees it: state, reason, who holds the start, per robot."""
        robots = []
        for name, robot in self._robots.items():
            jobs = robot.program.jobs
            total = sum(_length(j.points) for j in jobs) or 1.0
            done = sum(_length(j.points) for j in jobs[: robot.job])
            if robot.follower is not None:
                done += robot.follower.path.travelled
            robots.append(
                {
                    "robot": name,
                    "agent_id": robot.config.agent_id,
                    "status": robot.status,
                    "pen_down": robot.pen,
                    "job": min(robot.job + 1, len(jobs)),
                    "jobs": len(jobs),
                    "stroke": jobs[robot.job].stroke if not robot.done else None,
                    "strokes_done": [j.stroke for j in jobs[: robot.job] if j.stroke is not None],
                    "progress": round(min(1.0, done / total), 4),
                    "ready": _ready(robot),
                }
            )
        holding = [r["robot"] for r in robots if not r["ready"]]
        return {
            "state": self.state.value,
            "reason": self.reason,
            "kind": self.program.kind if self.program else None,
            "source": self.program.source if self.program else None,
            "released": self.released_at is not None,
            "holding_start": holding if self.released_at is None else [],
            "robots": robots,
            "errors": list(self.record.errors[-20:]) if self.record else [],
        }


def _short_of_end(points: tuple[tuple[float, float], ...], here: tuple[float, float]) -> float:
    """How far `here` is short of the path's end, along its last segment (<= 0: reached)."""
    (x0, y0), (x1, y1) = points[-2], points[-1]
    length = math.hypot(x1 - x0, y1 - y0)
    if length <= 0.0:
        return math.dist(here, points[-1])
    return ((x1 - here[0]) * (x1 - x0) + (y1 - here[1]) * (y1 - y0)) / length


def _ready(robot: _Robot) -> bool:
    """Whether the robot is at its start (or past it, or has no start to wait at)."""
    hold = robot.program.hold_after
    return hold is None or robot.holding or robot.job > hold + 1 or robot.done


def _reservation(robot: _Robot, rank: int) -> Reservation:
    """The floor `robot` claims now."""
    path = robot.program.jobs[robot.job].points if robot.follower is not None else ()
    return Reservation(rank, robot.position, path)


def _length(points: tuple[tuple[float, float], ...]) -> float:
    """Arc length of a polyline."""
    return sum(math.dist(a, b) for a, b in itertools.pairwise(points))
