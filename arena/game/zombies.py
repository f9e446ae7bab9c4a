"""Zombies: spawning at the edges, walking the flow field, separation, contact, animation states."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from arena.game import kernels
from arena.game.events import ZombieSpawned
from arena.game.geometry import clamp_to_bounds
from arena.game.nav import NavGrid
from arena.game.settings import RoundPlan
from arena.game.state import Flow, World, Zombies, ZombieState

Floats = npt.NDArray[np.float64]

CANDIDATES = 32
"""Random edge points tried per spawn; if none is far enough from every robot, it waits a tick."""

STRIDE_RADII = 2.5
"""A walk cycle covers this many of the zombie's radii."""

_SPAWN, _WALK, _ATTACK, _DYING = (int(s) for s in ZombieState)
_LOOPING = np.array([False, True, True, False])  # per ZombieState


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
    points = corner[side] + heading[side] * along[:, None]
    x, y = points[:, 0], points[:, 1]
    ok = ~world.blockers.inside(x, y, radius)
    if len(robots):
        gx, gy = x[:, None] - robots[None, :, 0], y[:, None] - robots[None, :, 1]
        reach = world.settings.spawn_min_distance_m
        ok &= (gx * gx + gy * gy >= reach * reach).all(axis=1)
    found = np.flatnonzero(ok)
    if not len(found):
        return None
    return float(x[found[0]]), float(y[found[0]])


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
    settings, nav = world.settings, world.nav
    radius = world.kind_radius[zombies.kind]
    state = zombies.state.copy()
    timer = zombies.timer + dt
    risen = (state == _SPAWN) & (timer >= settings.spawn_s)
    state[risen] = _WALK
    keep = (state != _DYING) | (timer < settings.death_s)
    x, y = zombies.x.copy(), zombies.y.copy()
    heading = zombies.heading.copy()
    moving = np.flatnonzero((state == _WALK) | (state == _ATTACK))
    targets = robots[hunted]

    if len(targets) and len(moving):
        tx, ty = np.ascontiguousarray(targets[:, 0]), np.ascontiguousarray(targets[:, 1])
        direct = 1.5 * max(nav.cell_w, nav.cell_h)
        dx, dy = kernels.steer(
            x[moving], y[moving], nav.grid, nav.alias, nav.blocked, nav.neighbours,
            nav.headings, nav.centres, flow.distance, tx, ty, direct,
        )  # fmt: skip
        step = zombies.speed[moving] * dt
        x[moving] += dx * step
        y[moving] += dy * step
        turning = (dx != 0) | (dy != 0)
        heading[moving[turning]] = np.arctan2(dy[turning], dx[turning])

    touching = np.full(len(x), -1, dtype=np.intp)
    solid = np.flatnonzero(state != _DYING)
    if len(solid):
        sx, sy, sr = x[solid], y[solid], radius[solid]
        kernels.separate(sx, sy, sr)
        if len(robots):
            rx, ry = np.ascontiguousarray(robots[:, 0]), np.ascontiguousarray(robots[:, 1])
            reach = sr + settings.robot_radius_m
            nearest = kernels.keep_off(sx, sy, reach, rx, ry, settings.contact_margin_m)
            touching[solid] = np.where((nearest >= 0) & hunted[nearest], nearest, -1)
        world.blockers.push_out(sx, sy, sr)
        clamp_to_bounds(settings.bounds, sx, sy, sr)
        x[solid], y[solid] = sx, sy

    state[moving] = np.where(touching[moving] >= 0, _ATTACK, _WALK)
    touching[state == _SPAWN] = -1  # rising zombies are harmless
    timer[state != zombies.state] = 0.0
    phase = _phase(world, state, timer, zombies.speed, radius)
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
    if keep.all():
        return Zombies(*columns), touching
    return Zombies(*(column[keep] for column in columns)), touching[keep]


def _phase(
    world: World, state: npt.NDArray[np.int64], timer: Floats, speed: Floats, radius: Floats
) -> Floats:
    """Animation phase: walk and attack cycles loop in [0, 1); rising and dying run 0 to 1 once."""
    settings = world.settings
    rate = np.array([settings.spawn_s, 1.0, settings.attack_cycle_s, settings.death_s])
    rate = 1.0 / np.maximum(rate, 1e-9)
    cycles = timer * np.where(state == _WALK, speed / (STRIDE_RADII * radius), rate[state])
    result: Floats = np.where(_LOOPING[state], cycles % 1.0, np.minimum(cycles, 1.0))
    return result
