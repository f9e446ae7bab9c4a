"""Rounds: a cleared round is followed by the next after the pause, with more and tougher zombies."""

from __future__ import annotations

import pytest

from arena.game import Event, GameState, RoundCleared, RoundStarted, ZombieKilled, ZombieSpawned
from arena.model.types import Pose2D
from tests.game_kit import aiming_bot, of, run, running, settings

A = Pose2D(1.5, 1.0, 0.0)


def test_a_cleared_round_starts_the_next_after_the_pause() -> None:
    game = settings(
        zombies_first_round=2, zombies_per_round=1, spawn_interval_s=0.5, round_pause_s=3.0
    )
    state = running(game, {"a": A}, quiet=False)
    times: dict[str, list[float]] = {"cleared": [], "started": []}

    def until(s: GameState, news: tuple[Event, ...]) -> bool:
        times["cleared"] += [s.t for e in news if isinstance(e, RoundCleared)]
        times["started"] += [s.t for e in news if isinstance(e, RoundStarted)]
        return len(times["started"]) >= 2

    state, events = run(state, aiming_bot("a", A), 90.0, until=until)
    cleared = of(events, RoundCleared)
    started = of(events, RoundStarted)
    assert [(e.round, e.pause_s) for e in cleared] == [(1, 3.0), (2, 3.0)]  # type: ignore[attr-defined]
    assert [(e.round, e.zombies) for e in started] == [(2, 3), (3, 4)]  # type: ignore[attr-defined]
    for done, begun in zip(times["cleared"], times["started"], strict=True):
        assert begun - done == pytest.approx(3.0, abs=0.05)
    spawned = of(events, ZombieSpawned)
    killed = of(events, ZombieKilled)
    assert len(killed) == 2 + 3
    assert len(spawned) == 2 + 3 + 1  # round 3's first zombie rises with the round
    # The bot is the only shooter: it scored everything, more per kill in round 2.
    assert state.score == sum(e.points for e in killed) == state.players[0].score  # type: ignore[attr-defined]
    assert state.round == 3 and state.players[0].kills == 5
    walker = game.zombie_kinds[0].points
    by_round = [e.points / walker for e in killed if e.kind == "walker"]  # type: ignore[attr-defined]
    assert by_round[:2] == [1, 1] and set(by_round[2:]) <= {2}


def test_no_zombie_comes_during_the_pause() -> None:
    game = settings(zombies_first_round=1, spawn_interval_s=0.1, round_pause_s=4.0)
    state = running(game, {"a": A}, quiet=False)
    state, events = run(
        state, aiming_bot("a", A), 60.0, until=lambda s, e: bool(of(e, RoundCleared))
    )
    assert of(events, RoundCleared)
    state, events = run(state, aiming_bot("a", A), 3.9)
    assert of(events, ZombieSpawned) == [] and of(events, RoundStarted) == []
    state, events = run(state, aiming_bot("a", A), 0.5)
    assert of(events, RoundStarted) and of(events, ZombieSpawned)
