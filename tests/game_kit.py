"""Helpers for the game rules tests: settings, a running game, placed zombies, ticking, a bot."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import replace

import numpy as np

from arena.game import (
    Bounds,
    Event,
    GamePhase,
    GameSettings,
    GameState,
    Inputs,
    Join,
    PlayerInput,
    new_game,
    step,
)
from arena.game.state import Zombies, ZombieState
from arena.model.types import Pose2D

DT = 1 / 30


def settings(**changes: object) -> GameSettings:
    """A 3 m x 2 m arena that waits for everyone to be ready (no countdown)."""
    base: dict[str, object] = {"bounds": Bounds(0.0, 0.0, 3.0, 2.0), "countdown_s": None}
    return GameSettings(**(base | changes))  # type: ignore[arg-type]


def joins(robots: Iterable[str], **join: float) -> tuple[Join, ...]:
    """Player `pN` joins with robot N for each robot name."""
    return tuple(Join(f"p-{robot}", robot, **join) for robot in robots)


def inputs(poses: dict[str, Pose2D], fire: Iterable[str] = (), **flags: bool) -> Inputs:
    """Fresh poses for the players of these robots; `fire` lists robots holding fire."""
    shooting = set(fire)
    return Inputs(
        players={
            f"p-{robot}": PlayerInput(pose, fire=robot in shooting, **flags)
            for robot, pose in poses.items()
        }
    )


def running(
    game: GameSettings, poses: dict[str, Pose2D], seed: int = 1, quiet: bool = True, **join: float
) -> GameState:
    """A game in round 1 with these robots; `quiet`: no zombies or pickups come by themselves."""
    state = new_game(game, "game-1", seed)
    state, _ = step(state, replace(inputs(poses), joins=joins(poses, **join)), DT)
    state, _ = step(state, inputs(poses, ready=True), DT)
    assert state.phase is GamePhase.RUNNING
    if quiet:
        state = replace(state, round_total=10**6, next_spawn_at=math.inf, next_pickup_at=math.inf)
    return state


def place(
    state: GameState, *zombies: tuple[float, float], kind: int = 0, hp: int = 3, speed: float = 0.2
) -> GameState:
    """Add walking zombies of one kind at these points."""
    n = len(zombies)
    xy = np.array(zombies, dtype=np.float64).reshape(n, 2)
    ids = np.arange(state.next_id, state.next_id + n, dtype=np.int64)
    added = Zombies(
        ids,
        np.full(n, kind, dtype=np.int64),
        np.full(n, int(ZombieState.WALK), dtype=np.int64),
        xy[:, 0].copy(),
        xy[:, 1].copy(),
        np.zeros(n),
        np.full(n, speed),
        np.full(n, hp, dtype=np.int64),
        np.zeros(n),
        np.zeros(n),
    )
    return replace(state, zombies=state.zombies.concat(added), next_id=state.next_id + n)


def run(
    state: GameState,
    given: Inputs | Callable[[GameState], Inputs],
    seconds: float,
    until: Callable[[GameState, tuple[Event, ...]], bool] | None = None,
    watch: Callable[[GameState], None] | None = None,
) -> tuple[GameState, list[Event]]:
    """Tick at 30 Hz for `seconds` (or until `until` holds); collect every event."""
    events: list[Event] = []
    for _ in range(round(seconds / DT)):
        state, news = step(state, given(state) if callable(given) else given, DT)
        events += news
        if watch is not None:
            watch(state)
        if until is not None and until(state, news):
            break
    return state, events


def of(events: Iterable[Event], kind: type[Event]) -> list[Event]:
    """The events of one type."""
    return [e for e in events if isinstance(e, kind)]


def aiming_bot(robot: str, at: Pose2D) -> Callable[[GameState], Inputs]:
    """Inputs for a robot standing at `at` that turns toward the nearest zombie and fires."""

    def given(state: GameState) -> Inputs:
        z = state.zombies
        alive = np.flatnonzero(z.state != int(ZombieState.DYING))
        if not len(alive):
            return inputs({robot: at})
        near = alive[np.argmin(np.hypot(z.x[alive] - at.x, z.y[alive] - at.y))]
        yaw = math.atan2(z.y[near] - at.y, z.x[near] - at.x)
        return inputs({robot: Pose2D(at.x, at.y, yaw)}, fire=[robot])

    return given
