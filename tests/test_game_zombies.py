"""Zombies: where they spawn, how they find robots around obstacles, separation, their states."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np

from arena.game import (
    Bounds,
    GameState,
    Obstacle,
    PlayerHit,
    ZombieSpawned,
    ZombieState,
    new_game,
    round_plan,
)
from arena.model.types import Pose2D
from tests.game_kit import DT, inputs, of, place, run, running, settings


def test_zombies_spawn_at_the_edges_and_never_near_a_robot() -> None:
    poses = {"a": Pose2D(0.3, 0.3, 0.0), "b": Pose2D(2.7, 1.0, 0.0), "c": Pose2D(1.5, 1.8, 0.0)}
    game = settings(spawn_interval_s=0.0, max_alive=200, zombies_first_round=150)
    state = running(game, poses, quiet=False)
    state, events = run(state, inputs(poses), 8.0)
    spawned = of(events, ZombieSpawned)
    assert len(spawned) >= 100
    for e in spawned:
        assert isinstance(e, ZombieSpawned)
        gap = min(math.hypot(e.x - p.x, e.y - p.y) for p in poses.values())
        assert gap >= 0.8 - 1e-9, e
        edge = min(e.x, e.y, 3.0 - e.x, 2.0 - e.y)
        assert edge <= 0.07 + 1e-9, e  # on the edge, inset by at most the largest zombie radius
    sides = {min(range(4), key=(e.x, e.y, 3 - e.x, 2 - e.y).__getitem__) for e in spawned}  # type: ignore[attr-defined]
    assert sides == {0, 1, 2, 3}


def test_no_spawn_while_every_edge_point_is_too_close_to_a_robot() -> None:
    poses = {"a": Pose2D(0.5, 0.4, 0.0)}
    game = settings(bounds=Bounds(0.0, 0.0, 1.0, 0.8), spawn_interval_s=0.0)
    state = running(game, poses, quiet=False)
    state, events = run(state, inputs(poses), 3.0)
    assert of(events, ZombieSpawned) == []
    assert len(state.zombies) == 0


def _wall_distance(x: float, y: float, wall: Obstacle) -> float:
    dx = max(wall.x - wall.size_x / 2 - x, 0.0, x - wall.x - wall.size_x / 2)
    dy = max(wall.y - wall.size_y / 2 - y, 0.0, y - wall.y - wall.size_y / 2)
    return math.hypot(dx, dy)


def test_a_zombie_behind_a_wall_walks_around_it_to_the_robot() -> None:
    wall = Obstacle.box(1.5, 0.75, 0.1, 1.5)  # from the floor's bottom edge up to y = 1.5
    robot = Pose2D(2.4, 0.4, 0.0)
    state = running(settings(obstacles=(wall,)), {"a": robot})
    state = place(state, (0.6, 0.4), speed=0.4)
    path: list[tuple[float, float]] = []

    def watch(s: GameState) -> None:
        path.append((float(s.zombies.x[0]), float(s.zombies.y[0])))

    state, events = run(
        state, inputs({"a": robot}), 20.0, until=lambda s, e: bool(of(e, PlayerHit)), watch=watch
    )
    assert of(events, PlayerHit), "the zombie never reached the robot"
    radius = state.world.kind_radius[0]
    assert min(_wall_distance(x, y, wall) for x, y in path) >= radius - 1e-6
    assert max(y for _, y in path) > 1.5  # through the gap above the wall


def test_zombies_do_not_stack() -> None:
    robot = Pose2D(2.8, 1.8, 0.0)
    state = running(settings(), {"a": robot})
    state = place(state, *[(0.8, 0.8)] * 12, speed=0.05)
    state, _ = run(state, inputs({"a": robot}), 1.5)
    z = state.zombies
    radius = state.world.kind_radius[z.kind]
    gap = np.hypot(z.x[:, None] - z.x[None, :], z.y[:, None] - z.y[None, :])
    reach = radius[:, None] + radius[None, :]
    np.fill_diagonal(gap, np.inf)
    assert (gap >= 0.8 * reach).all(), gap.min()


def test_a_zombie_stops_at_the_robot_attacks_and_dies_with_a_death_animation() -> None:
    robot = Pose2D(1.5, 1.0, 0.0)
    state = running(settings(), {"a": robot})
    state = place(state, (1.0, 1.0), hp=1, speed=0.3)
    state, _ = run(state, inputs({"a": robot}), 4.0, until=lambda s, e: bool(of(e, PlayerHit)))
    z = state.zombies
    assert z.state[0] == ZombieState.ATTACK
    reach = state.world.kind_radius[0] + state.settings.robot_radius_m
    assert math.hypot(z.x[0] - robot.x, z.y[0] - robot.y) >= reach - 1e-9  # not inside the robot
    assert 0.0 <= z.phase[0] < 1.0
    # Facing it, one shot kills it: it plays dying for death_s, then it is gone.
    aim = Pose2D(robot.x, robot.y, math.atan2(z.y[0] - robot.y, z.x[0] - robot.x))
    state, _ = run(state, inputs({"a": aim}, fire=["a"]), 0.2)
    assert state.zombies.state[0] == ZombieState.DYING
    phases = []
    state, _ = run(
        state, inputs({"a": aim}), state.settings.death_s + 0.2,
        watch=lambda s: phases.extend(s.zombies.phase.tolist()),
    )  # fmt: skip
    assert len(state.zombies) == 0
    assert phases == sorted(phases) and phases[-1] > 0.95


def test_a_risen_zombie_walks_and_the_walk_cycle_loops() -> None:
    robot = Pose2D(2.8, 1.8, 0.0)
    state = running(settings(spawn_interval_s=100.0), {"a": robot}, quiet=False)
    state, events = run(state, inputs({"a": robot}), 0.2)
    assert of(events, ZombieSpawned) and state.zombies.state[0] == ZombieState.SPAWN
    state, _ = run(state, inputs({"a": robot}), state.settings.spawn_s + 0.1)
    assert state.zombies.state[0] == ZombieState.WALK
    start = (state.zombies.x[0], state.zombies.y[0])
    phases: list[float] = []
    state, _ = run(
        state, inputs({"a": robot}), 3.0, watch=lambda s: phases.append(float(s.zombies.phase[0]))
    )
    assert (state.zombies.x[0], state.zombies.y[0]) != start
    assert any(b < a for a, b in itertools.pairwise(phases))  # wrapped around at least once


def test_count_speed_and_hit_points_rise_each_round_and_kinds_join_later() -> None:
    game = settings()
    plans = [round_plan(game, r, players=2) for r in range(1, 6)]
    assert [p.count for p in plans] == sorted({p.count for p in plans})
    assert all(a.speeds[0] < b.speeds[0] for a, b in itertools.pairwise(plans))
    assert plans[-1].hps[0] > plans[0].hps[0]
    kinds = game.zombie_kinds
    assert len({(k.speed_m_s, k.hp) for k in kinds}) >= 2
    runner, brute = game.kind_index("runner"), game.kind_index("brute")
    assert plans[0].weights[runner] == 0 and plans[1].weights[runner] > 0
    assert plans[1].weights[brute] == 0 and plans[2].weights[brute] > 0
    assert round_plan(game, 3, players=4).count > round_plan(game, 3, players=1).count
    hard = replace(game, difficulty="hard")
    assert round_plan(hard, 3, 1).count > round_plan(game, 3, 1).count


def test_spawns_follow_the_seed() -> None:
    poses = {"a": Pose2D(1.5, 1.0, 0.0)}
    game = settings(spawn_interval_s=0.1, zombies_first_round=20)

    def spawns(seed: int) -> list[tuple[float, float]]:
        _, events = run(running(game, poses, seed=seed, quiet=False), inputs(poses), 2.0)
        return [(e.x, e.y) for e in of(events, ZombieSpawned)]  # type: ignore[attr-defined]

    assert spawns(4) == spawns(4)
    assert spawns(4) != spawns(5)
    assert new_game(game, "g", 4).tick == 0 and DT > 0
