"""Pure state of a path mission for microcontroller robots: goal paths in segments, ready, go."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from arena.model.numbers import NotANumberError, NumberError, finite_number

MAX_PATH_POINTS = 10_000
MAX_COORDINATE_M = 1000.0


class MissionError(ValueError):
    """A request the mission state cannot honour; the message says why."""


class UnknownAgent(MissionError):
    """An agent id that is not part of the arena."""


@dataclass(frozen=True)
class GoalSegment:
    """One memory-sized piece of an agent's goal path: `id` counts from 1 to `total`, as the seed's
    Arduino firmware asks for them (`goal3/2` is agent 3's second segment)."""

    id: int
    total: int
    dt: float
    path: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class LocalEstimate:
    """A robot's own odometry estimate of its pose, as it reported it."""

    agent_id: int
    x: float
    y: float
    theta: float
    t: float


def cut_path(
    path: Sequence[tuple[float, float]], segment_size: int
) -> list[tuple[tuple[float, float], ...]]:
    """Cut a path into consecutive pieces of at most `segment_size` points (none when empty)."""
    if segment_size < 1:
        raise MissionError("segment size must be at least 1")
    points = tuple(path)
    return [points[i : i + segment_size] for i in range(0, len(points), segment_size)]


def validate_path(path: Iterable[Sequence[float]]) -> tuple[tuple[float, float], ...]:
    """Check a goal path: [x, y] pairs of finite metres within the arena's reach."""
    points: list[tuple[float, float]] = []
    for index, point in enumerate(path):
        if len(points) >= MAX_PATH_POINTS:
            raise MissionError(f"path is longer than {MAX_PATH_POINTS} points")
        if len(point) != 2:
            raise MissionError(f"point {index} must be [x, y]")
        try:
            points.append(
                (
                    finite_number(point[0], MAX_COORDINATE_M),
                    finite_number(point[1], MAX_COORDINATE_M),
                )
            )
        except NotANumberError:
            raise MissionError(f"point {index} must hold numbers") from None
        except NumberError:
            raise MissionError(f"point {index} is outside +-{MAX_COORDINATE_M:g} m") from None
    return tuple(points)


class Mission:
    """Goal paths, ready flags and local estimates of the agents of one mission."""

    def __init__(self, agent_ids: Iterable[int], segment_size: int, dt_s: float) -> None:
        """A mission over the arena's `agent_ids` with paths cut into `segment_size` points."""
        self.agent_ids = frozenset(agent_ids)
        self.segment_size = segment_size
        self.dt_s = dt_s
        self._paths: dict[int, list[tuple[tuple[float, float], ...]]] = {}
        self._ready: set[int] = set()
        self._local: dict[int, LocalEstimate] = {}

    def _check(self, agent_id: int) -> None:
        """Raise UnknownAgent if the agent is not part of this mission."""
        if agent_id not in self.agent_ids:
            raise UnknownAgent(f"unknown agent {agent_id}")

    @property
    def members(self) -> frozenset[int]:
        """The agents that must be ready: those with a goal path, or all when none has one."""
        return frozenset(self._paths) or self.agent_ids

    def set_path(self, agent_id: int, path: Iterable[Sequence[float]]) -> None:
        """Give `agent_id` a (validated) goal path; an empty path takes it out of the mission."""
        self._check(agent_id)
        points = validate_path(path)
        if points:
            self._paths[agent_id] = cut_path(points, self.segment_size)
        else:
            self._paths.pop(agent_id, None)
        self._ready.discard(agent_id)

    def segment(self, agent_id: int, number: int) -> GoalSegment:
        """Segment `number` (from 1) of the agent's path; an agent without a path has one empty
        segment, number 1 of 0."""
        self._check(agent_id)
        pieces = self._paths.get(agent_id, [])
        total = len(pieces)
        if number < 1 or number > max(total, 1):
            raise MissionError(
                f"segment {number} does not exist (agent {agent_id} has {total}, numbered from 1)"
            )
        return GoalSegment(number, total, self.dt_s, pieces[number - 1] if pieces else ())

    def set_ready(self, agent_id: int, ready: bool) -> None:
        """Mark `agent_id` ready (or not) to start."""
        self._check(agent_id)
        if ready:
            self._ready.add(agent_id)
        else:
            self._ready.discard(agent_id)

    def is_ready(self, agent_id: int) -> bool:
        """Whether `agent_id` said it is ready."""
        return agent_id in self._ready

    @property
    def go(self) -> bool:
        """True once every member agent is ready."""
        return self.members <= self._ready

    def report_local(self, estimate: LocalEstimate) -> None:
        """Keep an agent's own pose estimate (for the operator)."""
        self._check(estimate.agent_id)
        self._local[estimate.agent_id] = estimate

    def local(self, agent_id: int) -> LocalEstimate | None:
        """The agent's last reported own estimate, if any."""
        return self._local.get(agent_id)

    def reset(self) -> None:
        """Clear ready flags and local estimates (paths stay) for the next run."""
        self._ready.clear()
        self._local.clear()
