"""What a run drives, built when it starts (from the robots' poses then): per robot its jobs, an
optional schedule, and the record of planned vs driven."""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from arena.missions.files import MissionPlan
from arena.model.drawing import Job, Stroke, plan_jobs, share
from arena.model.paths import Point

MAX_DRIVEN = 50_000  # driven samples kept per robot in a run's record


@dataclass(frozen=True)
class Schedule:
    """Arc length to have reached by each time (s from the release), of a time-stamped path."""

    times: tuple[float, ...]
    lengths: tuple[float, ...]

    def target(self, t: float) -> float:
        """Arc length the robot should be at, t seconds after the release (linear between)."""
        if t <= self.times[0]:
            return self.lengths[0]
        if t >= self.times[-1]:
            return self.lengths[-1]
        i = bisect.bisect_right(self.times, t) - 1
        f = (t - self.times[i]) / (self.times[i + 1] - self.times[i])
        return self.lengths[i] + f * (self.lengths[i + 1] - self.lengths[i])

    def speed_cap(self, t: float, travelled: float, top: float) -> float:
        """The speed that keeps the robot on schedule: the schedule's pace plus a catch-up term,
        zero when ahead, at most `top`."""
        ahead = self.target(t + 0.5) - self.target(t)
        pace = ahead / 0.5
        return max(0.0, min(top, pace + 1.5 * (self.target(t) - travelled)))


@dataclass(frozen=True)
class RobotProgram:
    """One robot's part of a run: jobs in order, the job after which it waits for the start (the
    approach to its first point) and its schedule."""

    robot: str
    jobs: tuple[Job, ...]
    hold_after: int | None = None  # index of the job after which it waits for everyone
    schedule: Schedule | None = None


@dataclass(frozen=True)
class Program:
    """A whole run: `mission` (goal paths) or `drawing` (strokes), per robot."""

    kind: str
    source: str
    robots: tuple[RobotProgram, ...]
    strokes: tuple[Stroke, ...] = ()


def mission_program(
    plan: MissionPlan, robot_of: Mapping[int, str], here: Mapping[str, Point]
) -> Program:
    """Each agent's robot (those in `here`, i.e. driven server-side) drives to its first point,
    waits for the others, then follows its path, on schedule when the path has times."""
    robots: list[RobotProgram] = []
    for agent, waypoints in sorted(plan.paths.items()):
        robot = robot_of.get(agent)
        if robot is None or robot not in here:
            continue
        points = tuple((w.x, w.y) for w in waypoints)
        approach = Job((here[robot], points[0]), pen_down=False)
        path = Job(points if len(points) > 1 else (points[0], points[0]), pen_down=False)
        schedule = None
        if waypoints[0].t is not None:
            lengths = [0.0]
            for a, b in itertools.pairwise(points):
                lengths.append(lengths[-1] + math.dist(a, b))
            times = tuple(float(w.t or 0.0) - float(waypoints[0].t) for w in waypoints)
            schedule = Schedule(times, tuple(lengths))
        robots.append(RobotProgram(robot, (approach, path), hold_after=0, schedule=schedule))
    return Program("mission", plan.source, tuple(robots))


def drawing_program(strokes: Sequence[Stroke], here: Mapping[str, Point]) -> Program:
    """The strokes shared out between the robots in `here`, each drawn pen down with pen-up travel
    between them."""
    names = sorted(here)
    shares = share(strokes, [here[n] for n in names])
    robots = tuple(
        RobotProgram(name, tuple(plan_jobs(strokes, indices, here[name])))
        for name, indices in zip(names, shares, strict=True)
    )
    return Program("drawing", "drawing", robots, tuple(strokes))


@dataclass
class Record:
    """What happened in a run: planned jobs, driven samples (t, x, y, pen) per robot, errors."""

    program: Program
    started_at: float
    driven: dict[str, list[tuple[float, float, float, bool]]] = field(default_factory=dict)
    errors: list[dict[str, Any]] = field(default_factory=list)
    ended_at: float | None = None
    outcome: str | None = None

    def drove(self, robot: str, t: float, x: float, y: float, pen: bool) -> None:
        """Keep one driven sample (the oldest are kept once the cap is reached)."""
        samples = self.driven.setdefault(robot, [])
        if len(samples) < MAX_DRIVEN:
            samples.append((round(t - self.started_at, 3), round(x, 4), round(y, 4), pen))

    def error(self, t: float, robot: str | None, reason: str) -> None:
        """Keep one error (at most 1000)."""
        if len(self.errors) < 1000:
            self.errors.append(
                {"t": round(t - self.started_at, 3), "robot": robot, "reason": reason}
            )

    def as_json(self) -> dict[str, Any]:
        """The record as JSON-ready data."""
        return {
            "kind": self.program.kind,
            "source": self.program.source,
            "outcome": self.outcome,
            "duration_s": round((self.ended_at or self.started_at) - self.started_at, 3),
            "robots": {
                p.robot: {
                    "planned": [
                        {"points": [list(q) for q in j.points], "pen_down": j.pen_down}
                        for j in p.jobs
                    ],
                    "driven": [list(s) for s in self.driven.get(p.robot, [])],
                }
                for p in self.program.robots
            },
            "errors": list(self.errors),
        }
