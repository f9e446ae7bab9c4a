"""Firing, bullets (stopped by zombies, obstacles and bounds), scoring, and pickups."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace

import numpy as np
import numpy.typing as npt

from arena.game import kernels
from arena.game.events import (
    Event,
    PickupSpawned,
    PickupTaken,
    Shot,
    ZombieHit,
    ZombieKilled,
)
from arena.game.inputs import PlayerInput
from arena.game.state import (
    Bullets,
    Pickup,
    PickupKind,
    Player,
    World,
    Zombies,
    ZombieState,
)
from arena.model.types import Pose2D

Floats = npt.NDArray[np.float64]

PICKUP_TRIES = 32


def fire(
    world: World,
    players: tuple[Player, ...],
    poses: Mapping[str, Pose2D],
    inputs: Mapping[str, PlayerInput],
    t: float,
    next_id: int,
) -> tuple[tuple[Player, ...], Bullets | None, list[Event], int]:
    """Each active player holding fire whose cooldown is over shoots from their camera."""
    settings = world.settings
    shooters: list[tuple[int, float, float, float]] = []
    events: list[Event] = []
    out = list(players)
    for index, player in enumerate(players):
        pressed = inputs.get(player.id)
        pose = poses.get(player.id)
        if not (player.active and pressed is not None and pressed.fire and pose is not None):
            continue
        if t < player.next_fire_at:
            continue
        yaw = pose.yaw
        c, s = math.cos(yaw), math.sin(yaw)
        x = pose.x + player.camera_forward_m * c + player.camera_right_m * s
        y = pose.y + player.camera_forward_m * s - player.camera_right_m * c
        cooldown = settings.fire_cooldown_s
        if t < player.rapid_until:
            cooldown *= settings.rapid_fire_factor
        out[index] = replace(player, next_fire_at=t + cooldown)
        shooters.append((index, x, y, yaw))
        events.append(
            Shot(player.id, next_id + len(shooters) - 1, round(x, 3), round(y, 3), round(yaw, 4))
        )
    if not shooters:
        return players, None, events, next_id
    index_, x_, y_, yaw_ = (np.array(column) for column in zip(*shooters, strict=True))
    count = len(shooters)
    bullets = Bullets(
        np.arange(next_id, next_id + count, dtype=np.int64),
        index_.astype(np.int64),
        x_.astype(np.float64),
        y_.astype(np.float64),
        np.cos(yaw_),
        np.sin(yaw_),
        np.full(count, settings.bullet_range_m),
    )
    return tuple(out), bullets, events, next_id + count


def fly(
    world: World, bullets: Bullets, zombies: Zombies, dt: float
) -> tuple[Bullets, npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """Move bullets one tick; return the survivors and (zombie row, bullet owner) of each hit."""
    none = np.zeros(0, dtype=np.intp)
    if not len(bullets):
        return bullets, none, none
    settings = world.settings
    length = np.minimum(settings.bullet_speed_m_s * dt, bullets.left)
    sx, sy = bullets.dx * length, bullets.dy * length
    hittable = np.flatnonzero(zombies.state != int(ZombieState.DYING))
    radius = world.kind_radius[zombies.kind[hittable]]
    blockers = world.blockers
    wall, struck = kernels.shoot(
        bullets.x, bullets.y, sx, sy, world.bounds, blockers.boxes, blockers.cylinders,
        zombies.x[hittable], zombies.y[hittable], radius,
    )  # fmt: skip
    victim = np.where(struck >= 0, hittable[np.maximum(struck, 0)], -1) if len(hittable) else struck
    hit = victim >= 0
    left = bullets.left - length
    flying = ~hit & ~np.isfinite(wall) & (left > 1e-9)
    flown = Bullets(
        bullets.id[flying],
        bullets.owner[flying],
        (bullets.x + sx)[flying],
        (bullets.y + sy)[flying],
        bullets.dx[flying],
        bullets.dy[flying],
        left[flying],
    )
    return flown, victim[hit], bullets.owner[hit].astype(np.intp)


def damage(
    world: World,
    zombies: Zombies,
    victims: npt.NDArray[np.intp],
    owners: npt.NDArray[np.intp],
    players: tuple[Player, ...],
    round_number: int,
) -> tuple[Zombies, tuple[Player, ...], int, list[Event]]:
    """Apply bullet hits: hit points drop, dead zombies start dying, the first hitter scores."""
    if not len(victims):
        return zombies, players, 0, []
    settings = world.settings
    hp = zombies.hp.copy()
    np.subtract.at(hp, victims, settings.bullet_damage)
    rows, first = np.unique(victims, return_index=True)  # credit the first bullet to hit each
    killed = rows[hp[rows] <= 0]
    state = zombies.state.copy()
    timer = zombies.timer.copy()
    phase = zombies.phase.copy()
    state[killed] = int(ZombieState.DYING)
    timer[killed] = 0.0
    phase[killed] = 0.0
    np.maximum(hp, 0, out=hp)
    events: list[Event] = []
    out = list(players)
    gained = 0
    kills: dict[int, tuple[int, int]] = {}  # owner -> (kills, points) this tick
    names = [k.name for k in settings.zombie_kinds]
    hit = zip(
        zombies.id[rows].tolist(),
        zombies.kind[rows].tolist(),
        hp[rows].tolist(),
        owners[first].tolist(),
        strict=True,
    )
    for zombie_id, kind, left, owner in hit:
        player_id = players[owner].id
        if left > 0:
            events.append(ZombieHit(zombie_id, player_id, left))
            continue
        points = int(world.kind_points[kind]) * round_number
        gained += points
        count, total = kills.get(owner, (0, 0))
        kills[owner] = (count + 1, total + points)
        events.append(ZombieKilled(zombie_id, names[kind], player_id, points))
    for owner, (count, total) in kills.items():
        player = out[owner]
        out[owner] = replace(player, kills=player.kills + count, score=player.score + total)
    z = zombies
    zombies = Zombies(z.id, z.kind, state, z.x, z.y, z.heading, z.speed, hp, timer, phase)
    return zombies, tuple(out), gained, events


def take_pickups(
    world: World,
    pickups: tuple[Pickup, ...],
    players: tuple[Player, ...],
    poses: Mapping[str, Pose2D],
    t: float,
) -> tuple[tuple[Pickup, ...], tuple[Player, ...], list[Event]]:
    """Active robots that drive over a pickup take it; expired pickups vanish."""
    settings = world.settings
    reach = settings.robot_radius_m + settings.pickup_radius_m
    left: list[Pickup] = []
    out = list(players)
    events: list[Event] = []
    for pickup in pickups:
        if t >= pickup.expires_at:
            continue
        taker = next(
            (
                i
                for i, p in enumerate(out)
                if p.active
                and (pose := poses.get(p.id)) is not None
                and math.hypot(pose.x - pickup.x, pose.y - pickup.y) <= reach
            ),
            None,
        )
        if taker is None:
            left.append(pickup)
            continue
        player = out[taker]
        if pickup.kind is PickupKind.HEALTH:
            out[taker] = replace(player, lives=min(settings.lives, player.lives + 1))
        else:
            out[taker] = replace(player, rapid_until=t + settings.rapid_fire_s)
        events.append(PickupTaken(pickup.id, pickup.kind.value, player.id))
    return tuple(left), tuple(out), events


def place_pickup(
    world: World, rng: np.random.Generator, robots: Floats, pickup_id: int, t: float
) -> tuple[Pickup, PickupSpawned] | None:
    """A random pickup somewhere free, at least `spawn_min_distance_m` from every robot."""
    settings = world.settings
    b, r = settings.bounds, settings.pickup_radius_m
    x = rng.uniform(b.x_min + r, b.x_max - r, PICKUP_TRIES)
    y = rng.uniform(b.y_min + r, b.y_max - r, PICKUP_TRIES)
    found = world.blockers.first_clear(x, y, r, robots, settings.spawn_min_distance_m)
    if found is None:
        return None
    kind = (PickupKind.HEALTH, PickupKind.RAPID_FIRE)[int(rng.integers(2))]
    px, py = round(float(x[found]), 3), round(float(y[found]), 3)
    pickup = Pickup(pickup_id, kind, px, py, t + settings.pickup_lifetime_s)
    return pickup, PickupSpawned(pickup_id, kind.value, px, py)
