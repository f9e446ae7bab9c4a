"""The game's frozen settings: arena geometry, obstacles, zombie kinds, timings and difficulty."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from enum import StrEnum

from arena.config import GameConfig


class Shape(StrEnum):
    """The shape of a virtual obstacle."""

    BOX = "box"
    CYLINDER = "cylinder"


class Difficulty(StrEnum):
    """How many zombies come and how fast, as the operator sets it."""

    EASY = "easy"
    NORMAL = "normal"
    HARD = "hard"

    @property
    def factor(self) -> float:
        """Multiplier on zombie count and speed."""
        return {"easy": 0.75, "normal": 1.0, "hard": 1.3}[self.value]


@dataclass(frozen=True, slots=True)
class Bounds:
    """The playing field, an axis-aligned rectangle in world metres."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float

    def __post_init__(self) -> None:
        """Refuse values the rules cannot work with."""
        values = (self.x_min, self.y_min, self.x_max, self.y_max)
        if not all(math.isfinite(v) for v in values):
            raise ValueError("bounds must be finite numbers")
        if self.x_max <= self.x_min or self.y_max <= self.y_min:
            raise ValueError("bounds need x_min < x_max and y_min < y_max")

    @property
    def width(self) -> float:
        """Extent along x (m)."""
        return self.x_max - self.x_min

    @property
    def height(self) -> float:
        """Extent along y (m)."""
        return self.y_max - self.y_min

    def clamp(self, x: float, y: float) -> tuple[float, float]:
        """The point of the field nearest (x, y): (x, y) itself when it is inside."""
        return min(max(x, self.x_min), self.x_max), min(max(y, self.y_min), self.y_max)


@dataclass(frozen=True, slots=True)
class Obstacle:
    """A virtual obstacle standing on the floor: a box (size_x by size_y) or a cylinder.

    A cylinder's size_x and size_y are both its diameter. `height` is only drawn by clients.
    """

    shape: Shape
    x: float
    y: float
    size_x: float
    size_y: float
    height: float = 0.3

    def __post_init__(self) -> None:
        """Refuse values the rules cannot work with."""
        values = (self.x, self.y, self.size_x, self.size_y, self.height)
        if not all(math.isfinite(v) for v in values):
            raise ValueError("obstacle values must be finite numbers")
        if min(self.size_x, self.size_y, self.height) <= 0:
            raise ValueError("obstacle size and height must be positive")
        if self.shape is Shape.CYLINDER and self.size_x != self.size_y:
            raise ValueError("a cylinder's size is its diameter (size_x == size_y)")

    @classmethod
    def box(cls, x: float, y: float, size_x: float, size_y: float, height: float = 0.3) -> Obstacle:
        """An axis-aligned box centred at (x, y)."""
        return cls(Shape.BOX, x, y, size_x, size_y, height)

    @classmethod
    def cylinder(cls, x: float, y: float, diameter: float, height: float = 0.3) -> Obstacle:
        """An upright cylinder centred at (x, y)."""
        return cls(Shape.CYLINDER, x, y, diameter, diameter, height)


@dataclass(frozen=True, slots=True)
class ZombieKind:
    """One kind of zombie. From `first_round` on it is picked with relative weight `weight`."""

    name: str
    speed_m_s: float
    hp: int
    radius_m: float
    points: int
    first_round: int = 1
    weight: float = 1.0

    def __post_init__(self) -> None:
        """Refuse values the rules cannot work with."""
        if not self.name:
            raise ValueError("a zombie kind needs a name")
        if min(self.speed_m_s, self.radius_m, self.weight) <= 0 or self.hp < 1 or self.points < 0:
            raise ValueError(f"zombie kind {self.name!r}: speed, radius, weight and hp must be > 0")


DEFAULT_KINDS: tuple[ZombieKind, ...] = (
    ZombieKind("walker", speed_m_s=0.10, hp=2, radius_m=0.05, points=10),
    ZombieKind(
        "runner", speed_m_s=0.22, hp=1, radius_m=0.045, points=15, first_round=2, weight=0.4
    ),
    ZombieKind("brute", speed_m_s=0.07, hp=6, radius_m=0.07, points=30, first_round=3, weight=0.2),
)


@dataclass(frozen=True, slots=True)
class GameSettings:
    """Everything the rules need to know; fixed for a game except countdown and difficulty."""

    bounds: Bounds
    obstacles: tuple[Obstacle, ...] = ()
    spawn_min_distance_m: float = 0.8
    lives: int = 3
    invulnerable_s: float = 2.0
    tick_hz: float = 30.0
    difficulty: Difficulty = Difficulty.NORMAL
    countdown_s: float | None = 30.0  # None: wait until every joined player is ready
    round_pause_s: float = 5.0
    max_players: int = 10
    # Firing.
    fire_cooldown_s: float = 0.4
    bullet_speed_m_s: float = 2.5
    bullet_range_m: float = 3.0
    bullet_damage: int = 1
    # Robots.
    robot_radius_m: float = 0.08
    jolt_wheel_rad_s: float = 8.0
    jolt_s: float = 0.2
    # Zombies and rounds.
    zombie_kinds: tuple[ZombieKind, ...] = DEFAULT_KINDS
    zombies_first_round: int = 5
    zombies_per_round: int = 3
    zombies_per_extra_player: int = 2
    max_alive: int = 40
    spawn_interval_s: float = 1.0
    speed_growth: float = 0.06  # per round, on each kind's speed
    max_speed_factor: float = 1.8
    hp_growth: float = 0.25  # per round, on each kind's hit points
    spawn_s: float = 0.6  # rising from the ground: still and harmless
    death_s: float = 0.8  # the death animation before a zombie is removed
    attack_cycle_s: float = 0.6
    contact_margin_m: float = 0.01
    # Pickups.
    pickup_interval_s: float = 8.0
    pickup_lifetime_s: float = 15.0
    pickup_radius_m: float = 0.06
    max_pickups: int = 2
    rapid_fire_s: float = 8.0
    rapid_fire_factor: float = 0.35  # cooldown multiplier while rapid fire lasts
    # Players who drop out.
    frozen_out_s: float = 30.0
    away_out_s: float = 30.0
    # Navigation grid cell (m); enlarged when the arena would need more than MAX_CELLS.
    grid_cell_m: float = 0.1

    def __post_init__(self) -> None:
        """Refuse values the rules cannot work with."""
        self._check_numbers()
        positive = ("tick_hz", "bullet_speed_m_s", "robot_radius_m", "grid_cell_m", "lives")
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0")
        if self.countdown_s is not None and not (
            math.isfinite(self.countdown_s) and self.countdown_s >= 0
        ):
            raise ValueError("countdown_s must be None or a number >= 0")
        if not 1 <= self.max_players <= 10:
            raise ValueError("max_players must be 1 to 10")
        if not self.zombie_kinds or not any(k.first_round <= 1 for k in self.zombie_kinds):
            raise ValueError("zombie_kinds needs at least one kind that comes in round 1")
        if len({k.name for k in self.zombie_kinds}) != len(self.zombie_kinds):
            raise ValueError("zombie kind names must be unique")
        if self.rapid_fire_factor > 1:
            raise ValueError("rapid_fire_factor must be <= 1")
        object.__setattr__(self, "difficulty", Difficulty(self.difficulty))

    def _check_numbers(self) -> None:
        """Every number field is finite and >= 0."""
        for item in fields(self):
            value = getattr(self, item.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                continue
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{item.name} must be a finite number >= 0")

    def kind_index(self, name: str) -> int:
        """The index of the zombie kind called `name`."""
        return next(i for i, k in enumerate(self.zombie_kinds) if k.name == name)


@dataclass(frozen=True, slots=True)
class RoundPlan:
    """How a round's zombies look: how many, and each kind's speed and hit points."""

    round: int
    count: int
    speeds: tuple[float, ...]
    hps: tuple[int, ...]
    weights: tuple[float, ...] = field(default=())


def round_plan(settings: GameSettings, round_number: int, players: int) -> RoundPlan:
    """Count, speed and hit points rise each round; more players bring more zombies."""
    grow = round_number - 1
    factor = settings.difficulty.factor
    base = (
        settings.zombies_first_round
        + settings.zombies_per_round * grow
        + settings.zombies_per_extra_player * max(0, players - 1)
    )
    speed_factor = min(settings.max_speed_factor, (1 + settings.speed_growth * grow) * factor)
    kinds = settings.zombie_kinds
    return RoundPlan(
        round=round_number,
        count=max(1, round(base * factor)),
        speeds=tuple(k.speed_m_s * speed_factor for k in kinds),
        hps=tuple(math.ceil(k.hp * (1 + settings.hp_growth * grow)) for k in kinds),
        weights=tuple(k.weight if k.first_round <= round_number else 0.0 for k in kinds),
    )


def settings_from_config(config: GameConfig) -> GameSettings:
    """The rules' settings from arena.toml's validated [game] table."""
    x_min, y_min, x_max, y_max = config.bounds_m
    obstacles = tuple(
        Obstacle(Shape(o.type), o.x, o.y, o.size_x, o.size_y, o.height) for o in config.obstacles
    )
    same = {name: getattr(config, name) for name in _FROM_CONFIG}
    return GameSettings(
        bounds=Bounds(x_min, y_min, x_max, y_max),
        obstacles=obstacles,
        difficulty=Difficulty(config.difficulty),
        **same,
    )


# The numbers of [game] pass through unchanged (each is a GameSettings field of the same name);
# the seats' keys are arena.access.seats.SeatRules', not the rules'.
_SEAT_KEYS = ("max_seats_per_address", "ready_timeout_s", "kick_cooldown_s")
_FROM_CONFIG = tuple(
    f.name
    for f in fields(GameConfig)
    if f.name not in ("bounds_m", "obstacles", "difficulty", "bounds_from_camera", *_SEAT_KEYS)
)
