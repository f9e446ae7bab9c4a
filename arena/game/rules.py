"""The rules' one entry point: step(state, inputs, dt) -> (state, events). Pure: no I/O, no clock."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import numpy.typing as npt

from arena.game import combat, players, zombies
from arena.game.events import (
    Event,
    GameOver,
    Jolt,
    OutReason,
    PlayerHit,
    PlayerOut,
    RoundCleared,
    RoundStarted,
)
from arena.game.inputs import Inputs, Join, PlayerInput
from arena.game.settings import Bounds, round_plan
from arena.game.state import GamePhase, GameState, Player, World, Zombies, ZombieState, new_game
from arena.model.types import Pose2D, wrap_angle

MAX_DT = 0.25
"""A longer tick is cut to this, so nothing tunnels through a wall after a hiccup."""

Floats = npt.NDArray[np.float64]


def step(state: GameState, inputs: Inputs, dt: float) -> tuple[GameState, tuple[Event, ...]]:
    """Advance the game by `dt` seconds of game time with this tick's inputs."""
    if not (math.isfinite(dt) and dt >= 0):
        raise ValueError(f"dt must be a finite number >= 0, not {dt!r}")
    dt = min(dt, MAX_DT)
    t = state.t + dt
    events: list[Event] = []
    if inputs.joins:
        state, news = players.admit(state, inputs.joins)
        events += news
    state, news = players.depart(state, inputs)
    events += news
    crew, poses, news = players.observe(state, inputs, t)
    events += news
    if state.phase is GamePhase.RUNNING:
        return _play(state, crew, poses, inputs, t, dt, events), tuple(events)
    state = replace(state, players=crew, poses=poses, t=t, tick=state.tick + 1)
    if state.phase in (GamePhase.LOBBY, GamePhase.COUNTDOWN):
        state, news, go = players.gather(state, inputs.start, t)
        events += news
        if go:
            state, news = players.begin(state, t)
            events += news
            state, news = _next_round(state, t)
            events += news
    return state, tuple(events)


class _Dice:
    """This tick's random generator, made on first use from (seed, tick): replayable, pure."""

    def __init__(self, state: GameState) -> None:
        """Nothing is drawn until a rule needs randomness."""
        self._key = (state.seed & 0xFFFFFFFF, state.tick)
        self._rng: np.random.Generator | None = None

    def __call__(self) -> np.random.Generator:
        """The generator for this tick."""
        if self._rng is None:
            self._rng = np.random.default_rng(self._key)
        return self._rng


def _play(
    state: GameState,
    crew: tuple[Player, ...],
    poses: dict[str, Pose2D],
    inputs: Inputs,
    t: float,
    dt: float,
    events: list[Event],
) -> GameState:
    """One running tick: rounds, shots, bullets, zombies, hits, spawns, pickups, game over."""
    world = state.world
    settings = world.settings
    dice = _Dice(state)
    real_poses, poses = poses, _on_field(settings.bounds, poses)
    if state.pause_until is not None and t >= state.pause_until:
        state, news = _next_round(state, t)
        events += news

    crew, bullets, news, next_id = combat.fire(world, crew, poses, inputs.players, t, state.next_id)
    events += news
    flying = state.bullets if bullets is None else state.bullets.concat(bullets)
    flying, victims, owners = combat.fly(world, flying, state.zombies, dt)
    horde, crew, gained, news = combat.damage(
        world, state.zombies, victims, owners, crew, state.round
    )
    events += news

    on_floor = [i for i, p in enumerate(crew) if p.alive and p.id in poses]
    robots = _positions(crew, poses, on_floor)
    hunted = np.array([crew[i].active for i in on_floor], dtype=bool)
    flow = zombies.flow_toward(world.nav, state.flow, robots[hunted])
    horde, touching = zombies.advance(world, horde, flow, robots, hunted, dt)
    crew = _bitten(state, crew, poses, horde, touching, on_floor, t, events)

    standing = int(np.count_nonzero(horde.state != int(ZombieState.DYING)))
    spawned = state.round_spawned
    next_spawn_at = state.next_spawn_at
    due = state.pause_until is None and spawned < state.round_total and t >= next_spawn_at
    if due and standing < settings.max_alive:
        plan = round_plan(settings, state.round, sum(p.alive for p in crew))
        made = zombies.spawn_one(world, plan, dice(), robots, next_id)
        if made is not None:
            row, event = made
            horde = horde.concat(row)
            events.append(event)
            next_id += 1
            spawned += 1
            standing += 1
            next_spawn_at = t + settings.spawn_interval_s

    pickups, crew, news = combat.take_pickups(world, state.pickups, crew, poses, t)
    events += news
    next_pickup_at = state.next_pickup_at
    if t >= next_pickup_at:
        next_pickup_at = t + settings.pickup_interval_s
        if len(pickups) < settings.max_pickups:
            placed = combat.place_pickup(world, dice(), robots, next_id, t)
            if placed is not None:
                pickups += (placed[0],)
                events.append(placed[1])
                next_id += 1

    pause_until = state.pause_until
    if pause_until is None and spawned >= state.round_total and standing == 0:
        pause_until = t + settings.round_pause_s
        events.append(RoundCleared(state.round, settings.round_pause_s))

    state = replace(
        state,
        t=t,
        tick=state.tick + 1,
        players=crew,
        poses=real_poses,
        zombies=horde,
        bullets=flying,
        pickups=pickups,
        flow=flow,
        next_id=next_id,
        score=state.score + gained,
        round_spawned=spawned,
        next_spawn_at=next_spawn_at,
        next_pickup_at=next_pickup_at,
        pause_until=pause_until,
    )
    if all(not p.alive for p in crew):
        state = _over(state, t, events)
    return state


def _on_field(bounds: Bounds, poses: dict[str, Pose2D]) -> dict[str, Pose2D]:
    """Where the rules see each robot: its pose held inside the bounds.

    A robot driven past the edge is still within the zombies' reach and can still shoot into the
    field; seen where it is, zombies could not touch it and its bullets would stop at once, and a
    round could never end.
    """
    held = {}
    for player, pose in poses.items():
        x, y = bounds.clamp(pose.x, pose.y)
        held[player] = pose if (x, y) == (pose.x, pose.y) else Pose2D(x, y, pose.yaw)
    return held


def _positions(crew: tuple[Player, ...], poses: dict[str, Pose2D], which: list[int]) -> Floats:
    """(n, 2) last known robot positions of the chosen players."""
    points = [(pose.x, pose.y) for i in which if (pose := poses.get(crew[i].id)) is not None]
    return np.array(points, dtype=np.float64).reshape(-1, 2)


def _bitten(
    state: GameState,
    crew: tuple[Player, ...],
    poses: dict[str, Pose2D],
    horde: Zombies,
    touching: npt.NDArray[np.intp],
    on_floor: list[int],
    t: float,
    events: list[Event],
) -> tuple[Player, ...]:
    """Each active, vulnerable robot a zombie touches loses a life and gets a jolt."""
    if not (touching >= 0).any():
        return crew
    settings = state.settings
    out = list(crew)
    for target in np.unique(touching[touching >= 0]).tolist():
        index = on_floor[target]
        player = out[index]
        if t < player.invulnerable_until:
            continue
        biters = np.flatnonzero(touching == target)
        pose = poses[player.id]
        gx, gy = horde.x[biters] - pose.x, horde.y[biters] - pose.y
        biter = int(biters[(gx * gx + gy * gy).argmin()])
        bearing = math.atan2(float(horde.y[biter]) - pose.y, float(horde.x[biter]) - pose.x)
        direction = wrap_angle(bearing - pose.yaw)
        lives = player.lives - 1
        player = replace(player, lives=lives, invulnerable_until=t + settings.invulnerable_s)
        events.append(
            PlayerHit(player.id, player.robot, lives, round(direction, 4), int(horde.id[biter]))
        )
        events.append(_jolt(player, direction, settings.jolt_wheel_rad_s, settings.jolt_s))
        if lives <= 0:
            player = replace(player, out=OutReason.LIVES)
            events.append(PlayerOut(player.id, player.robot, OutReason.LIVES))
        out[index] = player
    return tuple(out)


def _jolt(player: Player, direction: float, wheel_rad_s: float, duration_s: float) -> Jolt:
    """A brief drive pulse away from the hit, turning away from its side, within wheel limits."""
    speed = min(wheel_rad_s, player.max_wheel_rad_s)
    back, turn = -math.cos(direction), -math.sin(direction)
    left, right = back - turn, back + turn
    scale = speed / max(abs(left), abs(right), 1e-9)
    return Jolt(player.robot, round(left * scale, 3), round(right * scale, 3), duration_s)


def _next_round(state: GameState, t: float) -> tuple[GameState, list[Event]]:
    """Start the next round: its zombies come one by one from the edges."""
    number = state.round + 1
    plan = round_plan(state.settings, number, sum(p.alive for p in state.players))
    state = replace(
        state,
        round=number,
        round_total=plan.count,
        round_spawned=0,
        next_spawn_at=t,
        pause_until=None,
    )
    return state, [RoundStarted(number, plan.count)]


def end_now(state: GameState, reason: str) -> tuple[GameState, GameOver | None]:
    """End a running game where it stands (`reason`: "shutdown"); the event carries the row for
    the store. A game that is not running has nothing to end (None)."""
    if state.phase is not GamePhase.RUNNING:
        return state, None
    events: list[Event] = []
    state = _over(state, state.t, events, reason)
    over = events[0]
    assert isinstance(over, GameOver)
    return state, over


def _over(state: GameState, t: float, events: list[Event], reason: str = "finished") -> GameState:
    """Every player is out: the game is over; the event carries the row for the store."""
    started = state.started_at if state.started_at is not None else t
    crew = state.players
    events.append(
        GameOver(
            game_id=state.game_id,
            score=state.score,
            rounds_reached=state.round,
            duration_s=round(t - started, 3),
            players=tuple(p.id for p in crew),
            robots=tuple(p.robot for p in crew),
            kills=tuple(p.kills for p in crew),
            reason=reason,
        )
    )
    return replace(
        state, phase=GamePhase.OVER, ended_at=t, bullets=state.bullets.take(np.zeros(0, np.intp))
    )


def warm_up(world: World) -> None:
    """Play two ticks of a throwaway game on `world` so that every compiled kernel is ready.

    The first use of a kernel compiles it (or loads it from numba's cache) for the argument
    types it sees; this takes seconds, so the game loop calls this once before its first tick.
    """
    b = world.settings.bounds
    here = Pose2D((b.x_min + b.x_max) / 2, (b.y_min + b.y_max) / 2, 0.0)
    given = Inputs(players={"warm-up": PlayerInput(here, ready=True, fire=True)})
    state = new_game(world, "warm-up", 0)
    state, _ = step(state, replace(given, joins=(Join("warm-up", "warm-up"),)), 0.0)
    reach = world.settings.robot_radius_m + float(world.kind_radius[0])
    i, f = np.zeros(1, dtype=np.int64), np.zeros(1)
    one = Zombies(
        i, i, np.full(1, int(ZombieState.WALK), dtype=np.int64), np.array([here.x + reach]),
        np.array([here.y]), f, f, np.ones(1, dtype=np.int64), f, f,
    )  # fmt: skip
    step(replace(state, zombies=one), given, 1e-3)
