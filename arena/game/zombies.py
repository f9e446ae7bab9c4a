"""Zombies: spawning at the edges, walking the flow field, separation, contact, animation states."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from arena.game import walk
from arena.game.events import ZombieSpawned
from arena.game.nav import NavGrid
from arena.game.settings import RoundPlan
from arena.game.state import Flow, World, Zombies, ZombieState

Floats = npt.NDArray[np.float64]

CANDIDATES = 32
"""Random edge points tried per spawn; if none is far enough from every robot, it waits a tick."""


_SPAWN = int(ZombieState.SPAWN)


def flow_toward(nav: NavGrid, flow: Flow, targets: Floats) -> Flow:
    """The flow field to `targets` (x, y rows); recomputed only when one changed cell."""
    cells = nav.free_cells(targets[:, 0], targets[:, 1]) if len(targets) else np.zeros(0, np.intp)
    key = tuple(sorted({int(c) for c in cells}))
    if key == flow.targets and len(flow.distance) == nav.free_count + 1:
        return flow
    return Flow(key, nav.field(np.array(key, dtype=np.intp)))


def spawn_point(
    world: World, rng: np.random.Generator, radius: float, robots: Floats
) -> tuple[float, float] | None:
    """A point on the bounds' edge, clear of obstacles and far enough from every robot."""
    b = world.settings.bounds
    x0, y0, x1, y1 = b.x_min + radius, b.y_min + radius, b.x_max - radius, b.y_max - radius
    # The edge inset by the radius, walked counter-clockwise: corners and unit steps per side.
    corner = np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
    heading = np.array([(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)])
    lengths = np.array([x1 - x0, y1 - y0, x1 - x0, y1 - y0])
    ends = np.cumsum(lengths)
    u = rng.uniform(0.0, ends[-1], CANDIDATES)
    side = np.minimum(np.searchsorted(ends, u, side="right"), 3)
    along = u - (ends - lengths)[side]
    x = corner[side, 0] + heading[side, 0] * along
    y = corner[side, 1] + heading[side, 1] * along
    found = world.blockers.first_clear(x, y, radius, robots, world.settings.spawn_min_distance_m)
    return None if found is None else (float(x[found]), float(y[found]))


def spawn_one(
    world: World, plan: RoundPlan, rng: np.random.Generator, robots: Floats, zombie_id: int
) -> tuple[Zombies, ZombieSpawned] | None:
    """One zombie of the round's mix at the edge, facing the arena's centre; None if no room."""
    weights = np.array(plan.weights)
    kind = int(rng.choice(len(weights), p=weights / weights.sum()))
    spot = spawn_point(world, rng, float(world.kind_radius[kind]), robots)
    if spot is None:
        return None
    x, y = spot
    bounds = world.settings.bounds
    heading = math.atan2(
        (bounds.y_min + bounds.y_max) / 2 - y, (bounds.x_min + bounds.x_max) / 2 - x
    )
    i = np.array([zombie_id, kind, _SPAWN], dtype=np.int64)
    row = Zombies(
        i[0:1], i[1:2], i[2:3], np.array([x]), np.array([y]), np.array([heading]),
        np.array([plan.speeds[kind]]), np.array([plan.hps[kind]], dtype=np.int64),
        np.zeros(1), np.zeros(1),
    )  # fmt: skip
    name = world.settings.zombie_kinds[kind].name
    return row, ZombieSpawned(zombie_id, name, round(x, 3), round(y, 3))


def advance(
    world: World,
    zombies: Zombies,
    flow: Flow,
    robots: Floats,
    hunted: npt.NDArray[np.bool_],
    dt: float,
) -> tuple[Zombies, npt.NDArray[np.intp]]:
    """Move every zombie one tick; return the zombies and, per zombie, the robot it touches (-1).

    `robots` are every robot on the floor (rows of x, y), which zombies walk around but do not
    enter; those marked in `hunted` (active players) are the ones they walk to and attack.
    """
    settings, nav, blockers = world.settings, world.nav, world.blockers
    direct = 1.5 * max(nav.cell_w, nav.cell_h)  # closer than this, straight at the robot
    timing = np.array([settings.spawn_s, settings.death_s, settings.attack_cycle_s, direct])
    state, timer, x, y, heading, phase, touching, keep = walk.advance(
        zombies.state, zombies.timer, zombies.x, zombies.y, zombies.heading, zombies.speed,
        world.kind_radius[zombies.kind], dt, timing,
        (nav.grid, nav.alias, nav.blocked, nav.neighbours, nav.headings, nav.centres),
        flow.distance,
        (np.ascontiguousarray(robots[:, 0]), np.ascontiguousarray(robots[:, 1]), hunted),
        np.array([settings.robot_radius_m, settings.contact_margin_m]),
        (blockers.boxes, blockers.cylinders, world.bounds),
    )  # fmt: skip
    columns = (
        zombies.id,
        zombies.kind,
        state,
        x,
        y,
        heading,
        zombies.speed,
        zombies.hp,
        timer,
        phase,
    )
    moved = Zombies(*columns)
    return (moved, touching) if keep.all() else (moved.take(keep), touching[keep])
