"""Lobby (joins, ready, countdown, operator start), freezing, browsers leaving, game over."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from arena.game import (
    CountdownCancelled,
    CountdownStarted,
    GameOver,
    GamePhase,
    GameStarted,
    GameState,
    Inputs,
    Join,
    JoinRefused,
    PlayerAway,
    PlayerBack,
    PlayerFrozen,
    PlayerHit,
    PlayerInput,
    PlayerJoined,
    PlayerLeft,
    PlayerOut,
    PlayerResumed,
    RoundStarted,
    Shot,
    new_game,
    set_countdown,
    step,
)
from arena.model.types import Pose2D
from tests.game_kit import DT, inputs, joins, of, place, run, running, settings

A, B = Pose2D(0.5, 0.5, 0.0), Pose2D(2.5, 1.5, math.pi)


def _lobby(
    countdown_s: float | None = None, robots: tuple[str, ...] = ("a", "b")
) -> tuple[GameState, dict[str, Pose2D]]:
    state = new_game(settings(countdown_s=countdown_s), "game-1", 3)
    poses = {r: Pose2D(0.3 + 0.2 * i, 0.5, 0.0) for i, r in enumerate(robots)}
    state, events = step(state, replace(inputs(poses), joins=joins(robots)), DT)
    assert [e.robot for e in of(events, PlayerJoined)] == list(robots)  # type: ignore[attr-defined]
    return state, poses


def _ready(poses: dict[str, Pose2D], *ready: str) -> Inputs:
    return Inputs(players={f"p-{r}": PlayerInput(p, ready=r in ready) for r, p in poses.items()})


def test_the_game_starts_when_every_joined_player_is_ready() -> None:
    state, poses = _lobby()
    state, events = run(state, _ready(poses, "a"), 5.0)
    assert state.phase is GamePhase.LOBBY and not of(events, CountdownStarted)
    state, events = step(state, _ready(poses, "a", "b"), DT)
    assert state.phase is GamePhase.RUNNING
    (started,) = of(events, GameStarted)
    assert started.players == ("p-a", "p-b") and started.robots == ("a", "b")  # type: ignore[attr-defined]
    assert [e.round for e in of(events, RoundStarted)] == [1]  # type: ignore[attr-defined]


def test_the_operators_countdown_starts_with_the_first_ready_player() -> None:
    state, poses = _lobby(countdown_s=5.0)
    state, events = run(state, _ready(poses), 2.0)
    assert state.phase is GamePhase.LOBBY
    state, events = step(state, _ready(poses, "b"), DT)
    assert state.phase is GamePhase.COUNTDOWN and [
        e.seconds for e in of(events, CountdownStarted)
    ] == [5.0]  # type: ignore[attr-defined]
    began = state.t
    state, events = run(
        state, _ready(poses, "b"), 10.0, until=lambda s, e: s.phase is GamePhase.RUNNING
    )
    assert state.phase is GamePhase.RUNNING
    assert state.t - began == pytest.approx(5.0, abs=DT + 1e-9)
    assert of(events, GameStarted)


def test_a_countdown_is_cancelled_when_nobody_is_ready_and_changed_by_the_operator() -> None:
    state, poses = _lobby(countdown_s=5.0)
    state, _ = step(state, _ready(poses, "a"), DT)
    state, events = step(state, _ready(poses), DT)
    assert state.phase is GamePhase.LOBBY and of(events, CountdownCancelled)
    state, _ = step(state, _ready(poses, "a"), DT)
    state = set_countdown(state, 1.0)
    state, _ = run(state, _ready(poses, "a"), 1.0 + 2 * DT)
    assert state.phase is GamePhase.RUNNING
    state, poses = _lobby(countdown_s=5.0)
    state, _ = step(state, _ready(poses, "a"), DT)
    state = set_countdown(state, None)
    assert state.phase is GamePhase.LOBBY
    state, _ = run(state, _ready(poses, "a"), 6.0)
    assert state.phase is GamePhase.LOBBY


def test_the_operator_can_start_a_game_nobody_is_ready_for() -> None:
    state, poses = _lobby()
    state, events = step(state, replace(_ready(poses), start=True), DT)
    assert state.phase is GamePhase.RUNNING and of(events, GameStarted)
    empty = new_game(settings(), "game-2", 1)
    empty, events = step(empty, Inputs(start=True), DT)
    assert empty.phase is GamePhase.LOBBY and events == ()


def test_joins_are_refused_after_the_start_when_full_or_for_a_taken_robot() -> None:
    state, poses = _lobby()
    state, events = step(
        state, replace(_ready(poses), joins=(Join("p-x", "a"), Join("p-a", "c"))), DT
    )
    assert [(e.player, e.reason) for e in of(events, JoinRefused)] == [  # type: ignore[attr-defined]
        ("p-x", "robot_taken"),
        ("p-a", "already_joined"),
    ]
    state, events = step(state, replace(_ready(poses), joins=(Join("p-a", "a"),)), DT)
    assert events == ()  # the same join again (a reload) is no news
    crowd = tuple(Join(f"p{i}", f"r{i}") for i in range(11))
    full, events = step(new_game(settings(), "g", 1), Inputs(joins=crowd), DT)
    assert len(full.players) == 10
    assert [(e.player, e.reason) for e in of(events, JoinRefused)] == [("p10", "full")]  # type: ignore[attr-defined]
    state, _ = step(state, _ready(poses, "a", "b"), DT)
    state, events = step(state, replace(_ready(poses), joins=(Join("p-late", "c"),)), DT)
    assert [e.reason for e in of(events, JoinRefused)] == ["started"]  # type: ignore[attr-defined]
    assert len(state.players) == 2


def test_leaving_the_lobby_removes_the_player_and_leaving_a_game_puts_them_out() -> None:
    state, poses = _lobby()
    state, events = step(state, replace(_ready(poses, "a"), leaves=("p-b",)), DT)
    assert [p.id for p in state.players] == ["p-a"] and of(events, PlayerLeft)
    assert state.phase is GamePhase.RUNNING  # the only one left is ready
    game = running(settings(), {"a": A, "b": B})
    game, events = step(game, replace(inputs({"a": A, "b": B}), kicks=("p-b",)), DT)
    assert [(e.player, e.reason) for e in of(events, PlayerOut)] == [("p-b", "kicked")]  # type: ignore[attr-defined]
    assert game.phase is GamePhase.RUNNING and len(game.players) == 2


def test_a_frozen_player_cannot_be_hit_or_fire_and_is_out_after_30_s() -> None:
    state = running(settings(), {"a": A, "b": B})
    reach = state.settings.robot_radius_m + state.world.kind_radius[0]
    state = place(state, (A.x + reach, A.y), speed=0.0)
    down = Inputs(
        players={
            "p-a": PlayerInput(A, link_up=False, fire=True),
            "p-b": PlayerInput(B),
        }
    )
    state, events = run(state, down, 29.0)
    assert [(e.player, e.reason) for e in of(events, PlayerFrozen)] == [("p-a", "link_down")]  # type: ignore[attr-defined]
    assert not of(events, PlayerHit) and not of(events, Shot)
    assert state.players[0].lives == 3 and state.players[0].alive
    state, events = run(state, down, 1.5)
    assert [(e.player, e.reason) for e in of(events, PlayerOut)] == [("p-a", "frozen")]  # type: ignore[attr-defined]
    assert state.phase is GamePhase.RUNNING  # b still plays


def test_a_stale_pose_freezes_and_a_fresh_one_resumes_with_a_grace_period() -> None:
    state = running(settings(), {"a": A})
    stale = Inputs(players={"p-a": PlayerInput(A, stale=True)})
    state, events = run(state, stale, 10.0)
    assert [e.reason for e in of(events, PlayerFrozen)] == ["pose_stale"]  # type: ignore[attr-defined]
    state, events = step(state, Inputs(players={}), DT)
    assert [e.reason for e in of(events, PlayerFrozen)] == ["no_input"]  # type: ignore[attr-defined]
    state, events = step(state, inputs({"a": A}), DT)
    assert of(events, PlayerResumed) and state.players[0].frozen is None
    assert state.players[0].invulnerable_until > state.t
    reach = state.settings.robot_radius_m + state.world.kind_radius[0]
    state = place(state, (A.x, A.y + reach), speed=0.0)
    state, events = run(state, inputs({"a": A}), 1.0)
    assert not of(events, PlayerHit)
    # The 30 s count restarts after a resume.
    state, events = run(state, stale, 25.0)
    assert not of(events, PlayerOut)


def test_a_player_whose_browser_left_has_30_s_to_come_back() -> None:
    state = running(settings(), {"a": A, "b": B})
    gone = Inputs(players={"p-a": PlayerInput(A, present=False), "p-b": PlayerInput(B)})
    state, events = run(state, gone, 20.0)
    assert [(e.player, e.grace_s) for e in of(events, PlayerAway)] == [("p-a", 30.0)]  # type: ignore[attr-defined]
    state, events = step(state, inputs({"a": A, "b": B}), DT)
    assert of(events, PlayerBack) and state.players[0].away_since is None
    state, events = run(state, gone, 31.0)
    assert [(e.player, e.reason) for e in of(events, PlayerOut)] == [("p-a", "away")]  # type: ignore[attr-defined]


def test_game_over_when_every_player_is_out_carries_the_row_for_the_store() -> None:
    state = running(settings(), {"a": A, "b": B})
    began = state.started_at
    assert began is not None
    state = replace(state, round=4, score=120)
    state = replace(
        state, players=(replace(state.players[0], kills=5), replace(state.players[1], kills=7))
    )
    state, _ = run(state, replace(inputs({"a": A, "b": B}), leaves=("p-a",)), 3.0)
    assert state.phase is GamePhase.RUNNING
    state, events = step(state, replace(inputs({"b": B}), kicks=("p-b",)), DT)
    (over,) = of(events, GameOver)
    assert isinstance(over, GameOver)
    assert (over.game_id, over.score, over.rounds_reached) == ("game-1", 120, 4)
    assert over.players == ("p-a", "p-b") and over.robots == ("a", "b") and over.kills == (5, 7)
    assert over.duration_s == pytest.approx(state.t - began, abs=1e-3)
    assert state.phase is GamePhase.OVER and state.ended_at == state.t
    state, events = run(state, inputs({"a": A, "b": B}, fire=["a"]), 1.0)
    assert events == [] and state.phase is GamePhase.OVER


def test_a_broken_pose_is_ignored_and_freezes_like_a_stale_one() -> None:
    state = running(settings(), {"a": A})
    state = place(state, (2.5, 1.5))
    broken = Inputs(players={"p-a": PlayerInput(Pose2D(math.nan, A.y, 0.0), fire=True)})
    state, events = run(state, broken, 1.0)
    assert [e.reason for e in of(events, PlayerFrozen)] == ["pose_stale"]  # type: ignore[attr-defined]
    assert state.poses["p-a"] == A and not of(events, Shot)
    assert np.isfinite(state.zombies.x).all() and np.isfinite(state.zombies.y).all()
    infinite = Inputs(players={"p-a": PlayerInput(Pose2D(A.x, A.y, math.inf))})
    state, _ = run(state, infinite, 0.5)
    assert state.poses["p-a"] == A


@pytest.mark.parametrize(
    "join",
    [
        {"player": "", "robot": "a"},
        {"player": "p", "robot": ""},
        {"player": "p", "robot": "a", "camera_forward_m": math.nan},
        {"player": "p", "robot": "a", "max_wheel_rad_s": 0.0},
    ],
)
def test_a_join_the_rules_cannot_use_is_refused_at_once(join: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        Join(**join)  # type: ignore[arg-type]
