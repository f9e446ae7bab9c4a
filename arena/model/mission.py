"""Pure state of a path mission for microcontroller robots: goal paths in segments, ready, go."""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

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


@dataclass(frozen=True)
class MissionState:
    """What of a mission outlives a restart: who said ready, whether it went, the agents' own
    estimates, and which goal paths the flags were for (`paths_digest`)."""

    paths_digest: str
    ready: frozenset[int] = frozenset()
    go: bool = False
    local: tuple[LocalEstimate, ...] = field(default=())


def segment_dt(times: Sequence[float], start: int, end: int, default: float) -> float:
    """The time step of the points `start..end-1` of a timed path: the mean interval between
    them, or for a lone point the interval from the one before it (`default` when it is first)."""
    if end - start >= 2:
        return (times[end - 1] - times[start]) / (end - 1 - start)
    if start >= 1:
        return times[start] - times[start - 1]
    return default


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
        self._dts: dict[int, list[float]] = {}  # per segment, from the path's own times
        self._ready: set[int] = set()
        self._go = False
        self._local: dict[int, LocalEstimate] = {}
        self._listeners: list[Callable[[], None]] = []

    def subscribe(self, listener: Callable[[], None]) -> Callable[[], None]:
        """Call `listener()` after every change of ready, go or a local estimate; returns the
        unsubscribe function."""
        self._listeners.append(listener)
        return lambda: self._listeners.remove(listener)

    def _changed(self) -> None:
        for listener in list(self._listeners):
            listener()

    def _check(self, agent_id: int) -> None:
        """Raise UnknownAgent if the agent is not part of this mission."""
        if agent_id not in self.agent_ids:
            raise UnknownAgent(f"unknown agent {agent_id}")

    @property
    def members(self) -> frozenset[int]:
        """The agents that must be ready: those with a goal path, or all when none has one."""
        return frozenset(self._paths) or self.agent_ids

    def set_path(
        self,
        agent_id: int,
        path: Iterable[Sequence[float]],
        times: Sequence[float] | None = None,
    ) -> None:
        """Give `agent_id` a (validated) goal path, with each point's time (s from the start)
        when the mission file has them; an empty path takes it out of the mission."""
        self._check(agent_id)
        points = validate_path(path)
        if times is not None and len(times) != len(points):
            raise MissionError(f"{len(times)} times for {len(points)} points")
        if points:
            pieces = cut_path(points, self.segment_size)
            self._paths[agent_id] = pieces
            if times is None:
                self._dts.pop(agent_id, None)
            else:
                starts = range(0, len(points), self.segment_size)
                self._dts[agent_id] = [
                    segment_dt(times, i, min(i + self.segment_size, len(points)), self.dt_s)
                    for i in starts
                ]
        else:
            self._paths.pop(agent_id, None)
            self._dts.pop(agent_id, None)
        self._ready.discard(agent_id)
        self._go = False
        self._changed()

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
        dts = self._dts.get(agent_id)
        dt = round(dts[number - 1], 6) if dts else self.dt_s
        return GoalSegment(number, total, dt, pieces[number - 1] if pieces else ())

    def set_ready(self, agent_id: int, ready: bool) -> None:
        """Mark `agent_id` ready (or not) to start; once every member was ready, go stays on."""
        self._check(agent_id)
        if ready:
            self._ready.add(agent_id)
        else:
            self._ready.discard(agent_id)
        if self.members <= self._ready:
            self._go = True
        self._changed()

    def set_go(self, go: bool) -> None:
        """The operator's go: on starts every agent now; off ends the run (ready flags cleared)."""
        self._go = go
        if not go:
            self._ready.clear()
        self._changed()

    def is_ready(self, agent_id: int) -> bool:
        """Whether `agent_id` said it is ready."""
        return agent_id in self._ready

    @property
    def go(self) -> bool:
        """True once every member agent was ready (or the operator said go), until the run ends."""
        return self._go

    def report_local(self, estimate: LocalEstimate) -> None:
        """Keep an agent's own pose estimate (for the operator)."""
        self._check(estimate.agent_id)
        self._local[estimate.agent_id] = estimate
        self._changed()

    def local(self, agent_id: int) -> LocalEstimate | None:
        """The agent's last reported own estimate, if any."""
        return self._local.get(agent_id)

    def reset(self) -> None:
        """Clear ready flags, go and local estimates (paths stay) for the next run."""
        self._ready.clear()
        self._go = False
        self._local.clear()
        self._changed()

    def end_run(self) -> None:
        """The run ended: go off and every agent asked for a new ready (estimates stay)."""
        if self._go or self._ready:
            self._ready.clear()
            self._go = False
            self._changed()

    def paths_digest(self) -> str:
        """A digest of the goal paths (with their time steps): which mission a state is of."""
        text = repr(sorted((a, p, self._dts.get(a)) for a, p in self._paths.items()))
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    def state(self) -> MissionState:
        """What a restart must not lose."""
        return MissionState(
            self.paths_digest(),
            frozenset(self._ready),
            self._go,
            tuple(self._local[a] for a in sorted(self._local)),
        )

    def restore(self, state: MissionState) -> None:
        """Take back a stored state: the agents' estimates always, ready and go only when they
        were for these same goal paths; agents no longer in the arena are left out."""
        self._local.update((e.agent_id, e) for e in state.local if e.agent_id in self.agent_ids)
        if state.paths_digest == self.paths_digest():
            self._ready = set(state.ready & self.agent_ids)
            self._go = state.go
        self._changed()
