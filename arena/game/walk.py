"""A zombie's tick, compiled with numba: state timers, steering, moving, collisions, animation."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from arena.game.kernels import Bools, Floats, Ints, compiled, keep_off, push_out, separate

SPAWN, WALK, ATTACK, DYING = 0, 1, 2, 3  # ZombieState
STRIDE_RADII = 2.5
"""A walk cycle covers this many of the zombie's radii."""


@compiled
def steer(
    x: Floats,
    y: Floats,
    grid: Floats,
    alias: Ints,
    blocked: Bools,
    neighbours: Ints,
    headings: Floats,
    centres: Floats,
    field: npt.NDArray[np.float32],
    tx: Floats,
    ty: Floats,
    direct: float,
) -> tuple[Floats, Floats]:
    """Unit walking directions: to the neighbour cell nearer a target, from a cell too close to an
    obstacle back to the nearest free one, or straight at a target within `direct` path length.

    grid = (x_min, y_min, cell_w, cell_h, columns, rows); field has an inf entry at its end.
    """
    n = len(x)
    dx = np.zeros(n)
    dy = np.zeros(n)
    x_min, y_min, cell_w, cell_h = grid[0], grid[1], grid[2], grid[3]
    columns, rows = int(grid[4]), int(grid[5])
    for i in range(n):
        column = min(max(int((x[i] - x_min) / cell_w), 0), columns - 1)
        row = min(max(int((y[i] - y_min) / cell_h), 0), rows - 1)
        raw = row * columns + column
        cell = alias[raw]
        if field[cell] <= direct and len(tx):
            best, nearest = np.inf, 0
            for k in range(len(tx)):
                d2 = (tx[k] - x[i]) ** 2 + (ty[k] - y[i]) ** 2
                if d2 < best:
                    best, nearest = d2, k
            d = max(math.sqrt(best), 1e-9)
            dx[i] = (tx[nearest] - x[i]) / d
            dy[i] = (ty[nearest] - y[i]) / d
        elif blocked[raw]:
            gx, gy = centres[cell, 0] - x[i], centres[cell, 1] - y[i]
            d = max(math.sqrt(gx * gx + gy * gy), 1e-9)
            dx[i], dy[i] = gx / d, gy / d
        else:
            best, step = field[cell], -1
            for k in range(8):
                other = neighbours[cell, k]
                if other >= 0 and field[other] < best:
                    best, step = field[other], k
            if step >= 0:
                dx[i], dy[i] = headings[cell, step, 0], headings[cell, step, 1]
    return dx, dy


@compiled
def advance(
    state: Ints,
    timer: Floats,
    x: Floats,
    y: Floats,
    heading: Floats,
    speed: Floats,
    radius: Floats,
    dt: float,
    timing: Floats,
    nav: tuple[Floats, Ints, Bools, Ints, Floats, Floats],
    field: npt.NDArray[np.float32],
    robots: tuple[Floats, Floats, Bools],
    contact: Floats,
    obstacles: tuple[Floats, Floats, Floats],
) -> tuple[Ints, Floats, Floats, Floats, Floats, Floats, Ints, Bools]:
    """One tick of every zombie: (state, timer, x, y, heading, phase, touching, keep).

    timing = (spawn_s, death_s, attack_cycle_s, direct path length); nav = the grid's spec, alias,
    blocked, neighbours, headings and centres; robots = (x, y, hunted); contact = (robot radius,
    contact margin); obstacles = (boxes, cylinders, bounds). `touching` is the hunted robot each
    zombie touches (-1); `keep` is False for zombies whose death animation ended.
    """
    n = len(x)
    old = state
    state = state.copy()
    timer = timer + dt
    x, y, heading = x.copy(), y.copy(), heading.copy()
    spawn_s, death_s, attack_s, direct = timing[0], timing[1], timing[2], timing[3]
    spec, alias, blocked, neighbours, headings, centres = nav
    rx, ry, hunted = robots
    for i in range(n):
        if state[i] == SPAWN and timer[i] >= spawn_s:
            state[i] = WALK
    keep = (state != DYING) | (timer < death_s)
    moving = np.nonzero((state == WALK) | (state == ATTACK))[0]
    tx, ty = rx[hunted], ry[hunted]
    if len(tx) and len(moving):
        dx, dy = steer(x[moving], y[moving], spec, alias, blocked, neighbours, headings, centres,
                       field, tx, ty, direct)  # fmt: skip
        for k in range(len(moving)):
            i = moving[k]
            x[i] += dx[k] * speed[i] * dt
            y[i] += dy[k] * speed[i] * dt
            if dx[k] != 0 or dy[k] != 0:
                heading[i] = math.atan2(dy[k], dx[k])
    touching = np.full(n, -1, dtype=np.intp)
    solid = np.nonzero(state != DYING)[0]
    if len(solid):
        sx, sy, sr = x[solid], y[solid], radius[solid]
        separate(sx, sy, sr)
        if len(rx):
            near = keep_off(sx, sy, sr + contact[0], rx, ry, contact[1])
            for k in range(len(solid)):
                if near[k] >= 0 and hunted[near[k]] and state[solid[k]] != SPAWN:
                    touching[solid[k]] = near[k]
        boxes, cylinders, bounds = obstacles
        push_out(sx, sy, sr, boxes, cylinders)
        for k in range(len(solid)):
            i = solid[k]
            x[i] = min(max(sx[k], bounds[0] + sr[k]), bounds[2] - sr[k])
            y[i] = min(max(sy[k], bounds[1] + sr[k]), bounds[3] - sr[k])
    phase = np.zeros(n)
    for i in range(n):
        if state[i] == WALK or state[i] == ATTACK:
            state[i] = ATTACK if touching[i] >= 0 else WALK
        if state[i] != old[i]:
            timer[i] = 0.0
        if state[i] == WALK:
            phase[i] = (timer[i] * speed[i] / (STRIDE_RADII * radius[i])) % 1.0
        elif state[i] == ATTACK:
            phase[i] = (timer[i] / max(attack_s, 1e-9)) % 1.0
        elif state[i] == SPAWN:
            phase[i] = min(timer[i] / max(spawn_s, 1e-9), 1.0)
        else:
            phase[i] = min(timer[i] / max(death_s, 1e-9), 1.0)
    return state, timer, x, y, heading, phase, touching, keep
