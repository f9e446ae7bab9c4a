"""What happened during a tick: typed frozen values the loop turns into messages and feedback."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from enum import StrEnum
from typing import Any, ClassVar


class JoinRefusal(StrEnum):
    """Why a join was refused."""

    STARTED = "started"
    FULL = "full"
    ROBOT_TAKEN = "robot_taken"
    ALREADY_JOINED = "already_joined"


class FreezeReason(StrEnum):
    """Why a player cannot be hit or fire this tick."""

    LINK_DOWN = "link_down"
    POSE_STALE = "pose_stale"
    NO_INPUT = "no_input"


class OutReason(StrEnum):
    """Why a player is out of the game (or, before the start, left the lobby)."""

    LIVES = "lives"
    FROZEN = "frozen"
    AWAY = "away"
    LEFT = "left"
    KICKED = "kicked"


@dataclass(frozen=True, slots=True)
class Event:
    """Base of every game event; `type` is its name on the wire."""

    type: ClassVar[str] = "event"

    def to_wire(self) -> dict[str, Any]:
        """Plain Python types: {"type": ..., field: value, ...}."""
        return {"type": self.type, **asdict(self)}


@dataclass(frozen=True, slots=True)
class PlayerJoined(Event):
    """A player joined the lobby with their robot."""

    type: ClassVar[str] = "player_joined"
    player: str
    robot: str


@dataclass(frozen=True, slots=True)
class JoinRefused(Event):
    """A join was refused, and why."""

    type: ClassVar[str] = "join_refused"
    player: str
    robot: str
    reason: JoinRefusal


@dataclass(frozen=True, slots=True)
class PlayerLeft(Event):
    """A player left the lobby (before the game started)."""

    type: ClassVar[str] = "player_left"
    player: str
    reason: OutReason


@dataclass(frozen=True, slots=True)
class CountdownStarted(Event):
    """The first player is ready: the game starts in `seconds` unless all are ready sooner."""

    type: ClassVar[str] = "countdown_started"
    seconds: float


@dataclass(frozen=True, slots=True)
class CountdownCancelled(Event):
    """Nobody is ready any more: back to the lobby."""

    type: ClassVar[str] = "countdown_cancelled"


@dataclass(frozen=True, slots=True)
class GameStarted(Event):
    """The game began with these players and robots."""

    type: ClassVar[str] = "game_started"
    game_id: str
    players: tuple[str, ...]
    robots: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class RoundStarted(Event):
    """A round began; `zombies` will come in it."""

    type: ClassVar[str] = "round_started"
    round: int
    zombies: int


@dataclass(frozen=True, slots=True)
class RoundCleared(Event):
    """Every zombie of the round is dead; the next round starts after `pause_s`."""

    type: ClassVar[str] = "round_cleared"
    round: int
    pause_s: float


@dataclass(frozen=True, slots=True)
class ZombieSpawned(Event):
    """A zombie rises at the edge of the arena."""

    type: ClassVar[str] = "zombie_spawned"
    zombie: int
    kind: str
    x: float
    y: float


@dataclass(frozen=True, slots=True)
class Shot(Event):
    """A player fired a bullet from their robot's camera along its heading."""

    type: ClassVar[str] = "shot"
    player: str
    bullet: int
    x: float
    y: float
    heading: float


@dataclass(frozen=True, slots=True)
class ZombieHit(Event):
    """A bullet hit a zombie that survives with `hp` hit points."""

    type: ClassVar[str] = "zombie_hit"
    zombie: int
    player: str
    hp: int


@dataclass(frozen=True, slots=True)
class ZombieKilled(Event):
    """A bullet killed a zombie; the player scored `points`."""

    type: ClassVar[str] = "zombie_killed"
    zombie: int
    kind: str
    player: str
    points: int


@dataclass(frozen=True, slots=True)
class PlayerHit(Event):
    """A zombie touched a robot. `direction`: where it came from, radians from the robot's
    heading, counter-clockwise (0 ahead, pi/2 on the left)."""

    type: ClassVar[str] = "player_hit"
    player: str
    robot: str
    lives: int
    direction: float
    zombie: int


@dataclass(frozen=True, slots=True)
class Jolt(Event):
    """Feedback on the real robot: drive its wheels at (left, right) rad/s for `duration_s`."""

    type: ClassVar[str] = "jolt"
    robot: str
    left: float
    right: float
    duration_s: float


@dataclass(frozen=True, slots=True)
class PlayerFrozen(Event):
    """The player cannot be hit or fire, and why."""

    type: ClassVar[str] = "player_frozen"
    player: str
    reason: FreezeReason


@dataclass(frozen=True, slots=True)
class PlayerResumed(Event):
    """A frozen player's robot is back (briefly invulnerable)."""

    type: ClassVar[str] = "player_resumed"
    player: str


@dataclass(frozen=True, slots=True)
class PlayerAway(Event):
    """The player's browser left; they are out unless they return within `grace_s`."""

    type: ClassVar[str] = "player_away"
    player: str
    grace_s: float


@dataclass(frozen=True, slots=True)
class PlayerBack(Event):
    """An away player's browser came back in time."""

    type: ClassVar[str] = "player_back"
    player: str


@dataclass(frozen=True, slots=True)
class PlayerOut(Event):
    """A player is out, and why."""

    type: ClassVar[str] = "player_out"
    player: str
    robot: str
    reason: OutReason


@dataclass(frozen=True, slots=True)
class PickupSpawned(Event):
    """A pickup ("health" or "rapid_fire") appeared."""

    type: ClassVar[str] = "pickup_spawned"
    pickup: int
    kind: str
    x: float
    y: float


@dataclass(frozen=True, slots=True)
class PickupTaken(Event):
    """A player's robot drove over a pickup."""

    type: ClassVar[str] = "pickup_taken"
    pickup: int
    kind: str
    player: str


@dataclass(frozen=True, slots=True)
class GameOver(Event):
    """Every player is out (or the server stops): the row for the store, and what each player
    is told."""

    type: ClassVar[str] = "game_over"
    game_id: str
    score: int
    rounds_reached: int
    duration_s: float
    players: tuple[str, ...]
    robots: tuple[str, ...]
    kills: tuple[int, ...]  # per player, in the order of `players`
    reason: str = "finished"  # or "shutdown": the server stopped while the game ran
