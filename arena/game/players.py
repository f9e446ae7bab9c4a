"""Players: joining the lobby, ready and countdown, freezing, browsers that leave, being out."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TypeGuard

from arena.game.events import (
    CountdownCancelled,
    CountdownStarted,
    Event,
    FreezeReason,
    GameStarted,
    JoinRefusal,
    JoinRefused,
    OutReason,
    PlayerAway,
    PlayerBack,
    PlayerFrozen,
    PlayerJoined,
    PlayerLeft,
    PlayerOut,
    PlayerResumed,
)
from arena.game.inputs import Inputs, Join, PlayerInput
from arena.game.state import GamePhase, GameState, Player
from arena.model.types import Pose2D

_OPEN = (GamePhase.LOBBY, GamePhase.COUNTDOWN)


def admit(state: GameState, joins: tuple[Join, ...]) -> tuple[GameState, list[Event]]:
    """Joins are taken until the game starts, up to `max_players`, one player per robot."""
    players = list(state.players)
    events: list[Event] = []
    for join in joins:
        same = next((p for p in players if p.id == join.player), None)
        if same is not None and same.robot == join.robot:
            continue  # joining twice (a reload) changes nothing
        reason = (
            JoinRefusal.STARTED
            if state.phase not in _OPEN
            else JoinRefusal.ALREADY_JOINED
            if same is not None
            else JoinRefusal.ROBOT_TAKEN
            if any(p.robot == join.robot for p in players)
            else JoinRefusal.FULL
            if len(players) >= state.settings.max_players
            else None
        )
        if reason is not None:
            events.append(JoinRefused(join.player, join.robot, reason))
            continue
        players.append(
            Player(
                join.player,
                join.robot,
                state.settings.lives,
                camera_forward_m=join.camera_forward_m,
                camera_right_m=join.camera_right_m,
                max_wheel_rad_s=join.max_wheel_rad_s,
            )
        )
        events.append(PlayerJoined(join.player, join.robot))
    return replace(state, players=tuple(players)), events


def depart(state: GameState, inputs: Inputs) -> tuple[GameState, list[Event]]:
    """Quits and kicks: before the start the player is removed, after it they are out."""
    gone = {p: OutReason.LEFT for p in inputs.leaves} | {p: OutReason.KICKED for p in inputs.kicks}
    if not gone or state.phase is GamePhase.OVER:
        return state, []
    events: list[Event] = []
    players: list[Player] = []
    for player in state.players:
        reason = gone.get(player.id)
        if reason is None or player.out is not None:
            players.append(player)
        elif state.phase in _OPEN:
            events.append(PlayerLeft(player.id, reason))
        else:
            players.append(replace(player, out=reason))
            events.append(PlayerOut(player.id, player.robot, reason))
    kept = {p.id for p in players}
    poses = {k: v for k, v in state.poses.items() if k in kept}
    return replace(state, players=tuple(players), poses=poses), events


def observe(
    state: GameState, inputs: Inputs, t: float
) -> tuple[tuple[Player, ...], dict[str, Pose2D], list[Event]]:
    """Poses, ready flags, freezing and presence; out (or removed) after the grace periods.

    Every pose given is kept (even a stale one is the best guess of where the robot is).
    """
    settings = state.settings
    running = state.phase is GamePhase.RUNNING
    events: list[Event] = []
    players: list[Player] = []
    poses = dict(state.poses)
    for player in state.players:
        if player.out is not None:
            players.append(player)
            continue
        given = inputs.players.get(player.id)
        if given is not None and _usable(given.pose):
            poses[player.id] = given.pose
        p = player
        if not running and given is not None and given.ready != player.ready:
            p = replace(p, ready=given.ready)
        p = _presence(p, given, t, settings.away_out_s, events)
        if running:
            p, news = _freeze(p, _frozen_reason(given), t, settings.invulnerable_s)
            events += news
            if p.frozen is not None and t - p.frozen_since >= settings.frozen_out_s:
                p = replace(p, out=OutReason.FROZEN)
                events.append(PlayerOut(p.id, p.robot, OutReason.FROZEN))
        if p.out is None and p.away_since is not None and t - p.away_since >= settings.away_out_s:
            if not running:
                events.append(PlayerLeft(p.id, OutReason.AWAY))
                poses.pop(p.id, None)
                continue
            p = replace(p, out=OutReason.AWAY)
            events.append(PlayerOut(p.id, p.robot, OutReason.AWAY))
        players.append(p)
    return tuple(players), poses, events


def _presence(
    player: Player, given: PlayerInput | None, t: float, away_out_s: float, events: list[Event]
) -> Player:
    """Mark the player away when its robot is gone, back when it returns (with the event)."""
    present = given.present if given is not None else player.away_since is None
    if present and player.away_since is not None:
        events.append(PlayerBack(player.id))
        return replace(player, away_since=None)
    if not present and player.away_since is None:
        events.append(PlayerAway(player.id, away_out_s))
        return replace(player, away_since=t)
    return player


def _frozen_reason(given: PlayerInput | None) -> FreezeReason | None:
    """Why a player cannot play this tick, or None."""
    if given is None:
        return FreezeReason.NO_INPUT
    if not given.link_up:
        return FreezeReason.LINK_DOWN
    if given.stale or not _usable(given.pose):
        return FreezeReason.POSE_STALE
    return None


def _usable(pose: Pose2D | None) -> TypeGuard[Pose2D]:
    """A pose with finite numbers (a broken one is ignored, as if the pose were stale)."""
    return pose is not None and math.isfinite(pose.x + pose.y + pose.yaw)


def _freeze(
    player: Player, reason: FreezeReason | None, t: float, grace_s: float
) -> tuple[Player, list[Event]]:
    """Enter, change or leave the frozen state; resuming gives a short invulnerability."""
    if reason == player.frozen:
        return player, []
    if reason is None:
        resumed = replace(
            player, frozen=None, invulnerable_until=max(player.invulnerable_until, t + grace_s)
        )
        return resumed, [PlayerResumed(player.id)]
    since = player.frozen_since if player.frozen is not None else t
    return replace(player, frozen=reason, frozen_since=since), [PlayerFrozen(player.id, reason)]


def gather(state: GameState, start: bool, t: float) -> tuple[GameState, list[Event], bool]:
    """Lobby rules: everyone ready, the operator's start, or the countdown after the first ready.

    Returns the state, events, and whether the game starts now.
    """
    players = state.players
    ready = sum(p.ready for p in players)
    countdown_s = state.settings.countdown_s
    if players and (start or ready == len(players)):
        return state, [], True
    if state.phase is GamePhase.LOBBY and ready and countdown_s is not None:
        counting = replace(state, phase=GamePhase.COUNTDOWN, countdown_until=t + countdown_s)
        return counting, [CountdownStarted(countdown_s)], countdown_s <= 0
    if state.phase is GamePhase.COUNTDOWN and not ready:
        back = replace(state, phase=GamePhase.LOBBY, countdown_until=None)
        return back, [CountdownCancelled()], False
    due = state.countdown_until is not None and t >= state.countdown_until
    return state, [], state.phase is GamePhase.COUNTDOWN and due


def begin(state: GameState, t: float) -> tuple[GameState, list[Event]]:
    """The game starts: every joined player plays with full lives."""
    lives = state.settings.lives
    players = tuple(replace(p, lives=lives, ready=False) for p in state.players)
    started = replace(
        state,
        phase=GamePhase.RUNNING,
        players=players,
        started_at=t,
        countdown_until=None,
        next_pickup_at=t + state.settings.pickup_interval_s,
    )
    event = GameStarted(
        state.game_id, tuple(p.id for p in players), tuple(p.robot for p in players)
    )
    return started, [event]
