"""Game rules tick time: 10 players, 200 zombies, 100 bullets, 10 obstacles; prints one JSON object.

`tick_ms` is wall time per step() call; `tick_cpu_ms` the thread's CPU time for it, which other
processes on a busy machine do not inflate. Robots drive circles (so the flow field is recomputed whenever one enters another cell) and hold
fire. Before each timed tick, outside the timing, the horde is topped up to 200 zombies and the
bullets to 100, so every tick carries the full load. As in the server (arena/app/memory.py), what
start-up made is frozen out of the garbage collector's way; `gc_in_ticks` counts the collections
that still ran inside a timed tick and the longest of them.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import platform
import statistics
import sys
import time
from dataclasses import replace

import numpy as np

from arena.game import (
    Bounds,
    GameSettings,
    Inputs,
    Join,
    Obstacle,
    PlayerInput,
    World,
    new_game,
    step,
    warm_up,
)
from arena.game.state import Bullets, GamePhase, GameState, Zombies, ZombieState
from arena.model.types import Pose2D
from bench.robots import percentiles

OBSTACLES = (
    Obstacle.box(1.0, 1.0, 0.4, 0.2),
    Obstacle.box(3.0, 1.0, 0.2, 0.6),
    Obstacle.box(2.0, 2.2, 0.8, 0.15),
    Obstacle.box(0.6, 2.4, 0.3, 0.3),
    Obstacle.box(3.4, 2.4, 0.3, 0.4),
    Obstacle.cylinder(2.0, 1.2, 0.3),
    Obstacle.cylinder(1.2, 1.8, 0.2),
    Obstacle.cylinder(2.8, 1.8, 0.25),
    Obstacle.cylinder(1.6, 0.5, 0.2),
    Obstacle.cylinder(2.6, 0.5, 0.2),
)


def _settings() -> GameSettings:
    """A 4 m x 3 m arena; lives and round size so large that nobody is out and the round lasts."""
    return GameSettings(
        bounds=Bounds(0.0, 0.0, 4.0, 3.0),
        obstacles=OBSTACLES,
        lives=1_000_000,
        invulnerable_s=0.5,
        zombies_first_round=100_000,
        max_alive=200,
        fire_cooldown_s=0.3,
    )


def _poses(players: int, t: float) -> list[Pose2D]:
    """Robots on circles of 0.3 m around fixed centres, 0.25 m/s."""
    poses = []
    for i in range(players):
        cx, cy = 0.6 + (i % 5) * 0.7, 0.8 + (i // 5) * 1.4
        angle = 0.8 * t + i
        poses.append(
            Pose2D(cx + 0.3 * math.cos(angle), cy + 0.3 * math.sin(angle), angle + math.pi / 2)
        )
    return poses


def _top_up(state: GameState, rng: np.random.Generator, zombies: int, bullets: int) -> GameState:
    """Add walking zombies and bullets at random free spots up to the wanted counts."""
    world = state.world
    b = world.settings.bounds
    horde, flying, next_id = state.zombies, state.bullets, state.next_id
    missing = zombies - int(np.count_nonzero(horde.state != int(ZombieState.DYING)))
    if missing > 0:
        x = rng.uniform(b.x_min + 0.1, b.x_max - 0.1, missing)
        y = rng.uniform(b.y_min + 0.1, b.y_max - 0.1, missing)
        world.blockers.push_out(x, y, np.full(missing, 0.07))
        kind = rng.integers(0, len(world.settings.zombie_kinds), missing)
        ids = np.arange(next_id, next_id + missing, dtype=np.int64)
        next_id += missing
        added = Zombies(
            ids, kind, np.full(missing, int(ZombieState.WALK), dtype=np.int64), x, y,
            np.zeros(missing), np.full(missing, 0.15), np.full(missing, 3, dtype=np.int64),
            np.zeros(missing), np.zeros(missing),
        )  # fmt: skip
        horde = horde.concat(added)
    missing = bullets - len(flying)
    if missing > 0:
        angle = rng.uniform(-math.pi, math.pi, missing)
        added_bullets = Bullets(
            np.arange(next_id, next_id + missing, dtype=np.int64),
            rng.integers(0, len(state.players), missing),
            rng.uniform(b.x_min + 0.05, b.x_max - 0.05, missing),
            rng.uniform(b.y_min + 0.05, b.y_max - 0.05, missing),
            np.cos(angle),
            np.sin(angle),
            np.full(missing, state.settings.bullet_range_m),
        )
        next_id += missing
        flying = flying.concat(added_bullets)
    return replace(state, zombies=horde, bullets=flying, next_id=next_id)


def _numpy_op_us(repeat: int = 3000) -> float:
    """Median time of one small numpy operation (adding two 200-float arrays), in microseconds.

    A yardstick for how fast this machine runs numpy right now: the tick is a few hundred such
    operations, so the ratio travels between machines and loads better than the milliseconds.
    """
    a = np.ones(200)
    samples = []
    for _ in range(repeat):
        began = time.perf_counter()
        np.add(a, a)
        samples.append(time.perf_counter() - began)
    return statistics.median(samples) * 1e6


def bench(players: int, zombies: int, bullets: int, ticks: int, warmup: int) -> dict[str, object]:
    """Run `warmup` + `ticks` loaded ticks at 30 Hz; time each step() call."""
    settings = _settings()
    op_before = _numpy_op_us()
    began = time.perf_counter()
    world = World.of(settings)
    build_s = time.perf_counter() - began
    began = time.perf_counter()
    warm_up(world)
    warm_s = time.perf_counter() - began
    gc.collect()
    gc.freeze()
    collections: list[float] = []
    gc_began = [0.0]

    def on_gc(phase: str, info: dict[str, int]) -> None:
        """Time each collection."""
        if phase == "start":
            gc_began[0] = time.perf_counter()
        else:
            collections.append(time.perf_counter() - gc_began[0])

    state = new_game(world, "bench", seed=7)
    joins = tuple(Join(f"p{i}", f"robot{i}", camera_forward_m=0.07) for i in range(players))
    rng = np.random.default_rng(3)
    dt = 1.0 / settings.tick_hz
    samples: list[float] = []
    cpu: list[float] = []
    recomputes = events = 0
    for tick in range(warmup + ticks):
        poses = _poses(players, state.t)
        given = {f"p{i}": PlayerInput(pose, fire=True, ready=True) for i, pose in enumerate(poses)}
        inputs = Inputs(players=given, joins=joins if tick == 0 else ())
        if state.phase is GamePhase.RUNNING:
            state = _top_up(state, rng, zombies, bullets)
        flow = state.flow
        collected = len(collections)
        gc.callbacks.append(on_gc)
        began, began_cpu = time.perf_counter(), time.thread_time()
        state, news = step(state, inputs, dt)
        elapsed, elapsed_cpu = time.perf_counter() - began, time.thread_time() - began_cpu
        gc.callbacks.remove(on_gc)
        if tick < warmup:
            del collections[collected:]
        else:
            samples.append(elapsed)
            cpu.append(elapsed_cpu)
            recomputes += state.flow is not flow
            events += len(news)
    assert state.phase is GamePhase.RUNNING, state.phase
    op_us = (op_before + _numpy_op_us()) / 2
    tick_ms = percentiles(samples)
    return {
        "benchmark": "game",
        "players": players,
        "zombies": zombies,
        "bullets": bullets,
        "obstacles": len(settings.obstacles),
        "ticks": ticks,
        "nav_cells": state.world.nav.columns * state.world.nav.rows,
        "nav_build_s": round(build_s, 3),
        "warm_up_s": round(warm_s, 3),
        "flow_recomputes": recomputes,
        "events": events,
        "tick_ms": tick_ms,
        "tick_cpu_ms": percentiles(cpu),
        "tick_min_ms": round(min(samples) * 1e3, 3),
        "gc_in_ticks": {
            "collections": len(collections),
            "max_ms": round(max(collections, default=0.0) * 1e3, 3),
        },
        "numpy_op_us": round(op_us, 3),
        "tick_p50_in_numpy_ops": round((tick_ms["p50"] or 0.0) * 1e3 / op_us),
        "targets": {"tick_p99_ms": 1.0},
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
    }


def main() -> int:
    """Parse arguments, run, print one JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--players", type=int, default=10)
    parser.add_argument("--zombies", type=int, default=200)
    parser.add_argument("--bullets", type=int, default=100)
    parser.add_argument("--ticks", type=int, default=3000)
    parser.add_argument("--warmup", type=int, default=60)
    args = parser.parse_args()
    print(json.dumps(bench(args.players, args.zombies, args.bullets, args.ticks, args.warmup)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
