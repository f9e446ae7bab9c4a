"""The game state: immutable values (frozen dataclasses, tuples, read-only arrays) a tick replaces."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from enum import IntEnum, StrEnum

import numpy as np
import numpy.typing as npt

from arena.game.events import FreezeReason, OutReason
from arena.game.geometry import Blockers
from arena.game.nav import NavGrid, nav_grid
from arena.game.settings import Difficulty, GameSettings
from arena.model.types import Pose2D

Floats = npt.NDArray[np.float64]
Ints = npt.NDArray[np.int64]


class GamePhase(StrEnum):
    """Where the game is (the `state` of `GET /api/game`)."""

    LOBBY = "lobby"
    COUNTDOWN = "countdown"
    RUNNING = "running"
    OVER = "over"


class ZombieState(IntEnum):
    """What a zombie is doing, for the client's animation."""

    SPAWN = 0  # rising from the ground: still, harmless, can be shot
    WALK = 1
    ATTACK = 2  # touching a robot
    DYING = 3  # the death animation; removed when it ends


@dataclass(frozen=True, eq=False)
class World:
    """The static part of a game: settings and the geometry derived from them."""

    settings: GameSettings
    nav: NavGrid
    blockers: Blockers
    bounds: Floats  # x_min, y_min, x_max, y_max
    kind_radius: Floats  # per zombie kind
    kind_points: Ints

    @classmethod
    def of(cls, settings: GameSettings) -> World:
        """Derive the geometry (the navigation grid is cached per layout)."""
        kinds, b = settings.zombie_kinds, settings.bounds
        margin = max(k.radius_m for k in kinds)
        nav = nav_grid(settings.bounds, settings.obstacles, settings.grid_cell_m, margin)
        return cls(
            settings,
            nav,
            Blockers.of(settings.obstacles),
            np.array([b.x_min, b.y_min, b.x_max, b.y_max]),
            np.array([k.radius_m for k in kinds], dtype=np.float64),
            np.array([k.points for k in kinds], dtype=np.int64),
        )


@dataclass(frozen=True, slots=True)
class Player:
    """One player and the robot they drive."""

    id: str
    robot: str
    lives: int
    camera_forward_m: float = 0.0
    camera_right_m: float = 0.0
    max_wheel_rad_s: float = 20.0
    ready: bool = False
    kills: int = 0
    score: int = 0
    out: OutReason | None = None  # None while in the game
    frozen: FreezeReason | None = None
    frozen_since: float = 0.0
    away_since: float | None = None
    invulnerable_until: float = 0.0
    next_fire_at: float = 0.0
    rapid_until: float = 0.0

    @property
    def alive(self) -> bool:
        """Still in the game (maybe frozen)."""
        return self.out is None

    @property
    def active(self) -> bool:
        """Can be hit, can fire and is a zombie target (running, it then has a fresh pose)."""
        return self.out is None and self.frozen is None


def _readonly(*arrays: npt.NDArray[np.generic]) -> None:
    for array in arrays:
        array.setflags(write=False)


@dataclass(frozen=True, slots=True)
class Zombies:
    """Every zombie as columns (struct of arrays), one row per zombie."""

    id: Ints
    kind: Ints
    state: Ints
    x: Floats
    y: Floats
    heading: Floats
    speed: Floats
    hp: Ints
    timer: Floats  # seconds in the current state
    phase: Floats  # animation phase in [0, 1)

    def __post_init__(self) -> None:
        """Arrays in a state are read-only."""
        _readonly(*(getattr(self, name) for name in self.__slots__))

    def __len__(self) -> int:
        """How many rows."""
        return len(self.id)

    @classmethod
    def empty(cls) -> Zombies:
        """No zombies."""
        i, f = np.zeros(0, dtype=np.int64), np.zeros(0)
        return cls(i, i, i, f, f, f, f, i, f, f)

    def take(self, keep: npt.NDArray[np.bool_] | npt.NDArray[np.intp]) -> Zombies:
        """The rows selected by a mask or indices."""
        return Zombies(*(getattr(self, name)[keep] for name in self.__slots__))

    def concat(self, other: Zombies) -> Zombies:
        """These rows followed by `other`'s."""
        return Zombies(
            *(np.concatenate([getattr(self, n), getattr(other, n)]) for n in self.__slots__)
        )


@dataclass(frozen=True, slots=True)
class Bullets:
    """Every bullet in flight as columns: position, unit direction, range left, shooter."""

    id: Ints
    owner: Ints  # index into GameState.players
    x: Floats
    y: Floats
    dx: Floats
    dy: Floats
    left: Floats  # metres it may still fly

    def __post_init__(self) -> None:
        """Arrays in a state are read-only."""
        _readonly(*(getattr(self, name) for name in self.__slots__))

    def __len__(self) -> int:
        """How many rows."""
        return len(self.id)

    @classmethod
    def empty(cls) -> Bullets:
        """No bullets."""
        i, f = np.zeros(0, dtype=np.int64), np.zeros(0)
        return cls(i, i, f, f, f, f, f)

    def take(self, keep: npt.NDArray[np.bool_] | npt.NDArray[np.intp]) -> Bullets:
        """The rows selected by a mask or indices."""
        return Bullets(*(getattr(self, name)[keep] for name in self.__slots__))

    def concat(self, other: Bullets) -> Bullets:
        """These rows followed by `other`'s."""
        return Bullets(
            *(np.concatenate([getattr(self, n), getattr(other, n)]) for n in self.__slots__)
        )


class PickupKind(StrEnum):
    """What a pickup gives."""

    HEALTH = "health"  # one life back, up to the starting lives
    RAPID_FIRE = "rapid_fire"  # a shorter cooldown for a while


@dataclass(frozen=True, slots=True)
class Pickup:
    """A pickup lying on the floor until `expires_at`."""

    id: int
    kind: PickupKind
    x: float
    y: float
    expires_at: float


@dataclass(frozen=True, slots=True)
class Flow:
    """The distance field to the active robots' cells, kept while they stay in the same cells."""

    targets: tuple[int, ...] = ()
    distance: npt.NDArray[np.float32] = field(default_factory=lambda: np.zeros(0, dtype=np.float32))


@dataclass(frozen=True, slots=True)
class GameState:
    """One game from lobby to game over. Time `t` is game time: the sum of the ticks' dt."""

    world: World
    game_id: str
    seed: int
    phase: GamePhase = GamePhase.LOBBY
    t: float = 0.0
    tick: int = 0
    players: tuple[Player, ...] = ()
    poses: Mapping[str, Pose2D] = field(default_factory=dict)  # last known, per player
    zombies: Zombies = field(default_factory=Zombies.empty)
    bullets: Bullets = field(default_factory=Bullets.empty)
    pickups: tuple[Pickup, ...] = ()
    flow: Flow = field(default_factory=Flow)
    next_id: int = 1
    score: int = 0
    round: int = 0
    round_total: int = 0  # zombies this round
    round_spawned: int = 0
    next_spawn_at: float = 0.0
    pause_until: float | None = None  # between rounds
    countdown_until: float | None = None
    started_at: float | None = None
    ended_at: float | None = None
    next_pickup_at: float = 0.0

    @property
    def settings(self) -> GameSettings:
        """The game's settings."""
        return self.world.settings

    def player(self, player_id: str) -> Player | None:
        """The player called `player_id`, or None."""
        return next((p for p in self.players if p.id == player_id), None)


def new_game(settings: GameSettings | World, game_id: str, seed: int) -> GameState:
    """A fresh game in the lobby. All randomness comes from `seed` (and the tick number)."""
    world = settings if isinstance(settings, World) else World.of(settings)
    return GameState(world=world, game_id=game_id, seed=seed)


def set_countdown(state: GameState, seconds: float | None) -> GameState:
    """The operator's lobby countdown (None: wait until everyone is ready); a running one restarts."""
    world = replace(state.world, settings=replace(state.settings, countdown_s=seconds))
    if state.phase is not GamePhase.COUNTDOWN:
        return replace(state, world=world)
    if seconds is None:
        return replace(state, world=world, phase=GamePhase.LOBBY, countdown_until=None)
    return replace(state, world=world, countdown_until=state.t + seconds)


def set_difficulty(state: GameState, difficulty: Difficulty | str) -> GameState:
    """The operator's difficulty; it applies from the next round on."""
    settings = replace(state.settings, difficulty=Difficulty(difficulty))
    return replace(state, world=replace(state.world, settings=settings))
