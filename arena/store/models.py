"""Value objects of the score store: a finished game, a high-score row, statistics."""

from __future__ import annotations

import hashlib
import unicodedata
import uuid
from dataclasses import dataclass
from datetime import datetime

MAX_PLAYERS = 10
NICKNAME_MAX = 24
MAX_INT4 = 2**31 - 1
ENDINGS = ("finished", "shutdown")


def session_hash(token: str) -> bytes:
    """What the store keeps of a seat token (a session cookie's secret): its SHA-256."""
    return hashlib.sha256(token.encode()).digest()


# Characters that reorder or break the text they sit in: a nickname containing them could
# garble or spoof the leaderboard row around it (bidi embeddings, overrides and isolates).
_BIDI_CONTROLS = frozenset("\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")
# Cc: C0/C1 controls (NUL, newline, escape...); Zl/Zp: line and paragraph separators; Cs: a lone
# surrogate (from a JSON \udXXX escape), which is no text PostgreSQL or a file could store.
_FORBIDDEN_CATEGORIES = frozenset({"Cc", "Zl", "Zp", "Cs"})


def validate_nickname(raw: object) -> str:
    """Return the nickname trimmed and NFC-normalized, or raise ValueError saying why."""
    if not isinstance(raw, str):
        raise ValueError(f"nickname must be a string, not {type(raw).__name__}")
    nickname = unicodedata.normalize("NFC", raw).strip()
    if not nickname:
        raise ValueError("nickname is empty")
    if len(nickname) > NICKNAME_MAX:
        raise ValueError(f"nickname is {len(nickname)} characters long (at most {NICKNAME_MAX})")
    for char in nickname:
        if unicodedata.category(char) in _FORBIDDEN_CATEGORIES or char in _BIDI_CONTROLS:
            raise ValueError(f"nickname contains the control character U+{ord(char):04X}")
    return nickname


def _require_int(name: str, value: object, low: int, high: int) -> None:
    """Raise ValueError unless `value` is an int (not a bool) in [low, high]."""
    if not isinstance(value, int) or isinstance(value, bool):
        raise ValueError(f"{name} must be an integer, not {type(value).__name__}")
    if not low <= value <= high:
        raise ValueError(f"{name}: {value} is outside {low}..{high}")


@dataclass(frozen=True, slots=True)
class GameResult:
    """One finished game, as stored in `games` (the seed's statistics table)."""

    id: uuid.UUID
    started_at: datetime
    ended_at: datetime
    players: int
    rounds_reached: int
    score: int
    robots: tuple[str, ...] = ()
    ended_by: str = "finished"  # or "shutdown": the server stopped while it ran (ENDINGS)
    # SHA-256 of each player's seat token: the sessions that may register its nickname
    sessions: tuple[bytes, ...] = ()

    def __post_init__(self) -> None:
        """Reject values the database constraints would refuse, before they reach an outbox."""
        if not isinstance(self.id, uuid.UUID):
            raise ValueError(f"id must be a UUID, not {type(self.id).__name__}")
        for name in ("started_at", "ended_at"):
            value = getattr(self, name)
            if not isinstance(value, datetime) or value.utcoffset() is None:
                raise ValueError(f"{name} must be a timezone-aware datetime")
        if self.ended_at < self.started_at:
            raise ValueError("ended_at is before started_at")
        _require_int("players", self.players, 1, MAX_PLAYERS)
        _require_int("rounds_reached", self.rounds_reached, 0, MAX_INT4)
        _require_int("score", self.score, 0, MAX_INT4)
        if not isinstance(self.robots, tuple) or not all(
            isinstance(name, str) and name and "\x00" not in name for name in self.robots
        ):
            raise ValueError("robots must be a tuple of non-empty robot names")
        if self.ended_by not in ENDINGS:
            raise ValueError(f"ended_by must be one of {', '.join(ENDINGS)}")
        if (
            not isinstance(self.sessions, tuple)
            or len(self.sessions) > MAX_PLAYERS
            or not all(isinstance(h, bytes) and len(h) == 32 for h in self.sessions)
        ):
            raise ValueError("sessions must be a tuple of SHA-256 digests, one per player")


@dataclass(frozen=True, slots=True)
class HighScore:
    """One leaderboard row; `created_at` is when its game ended."""

    id: int
    game_id: uuid.UUID
    nickname: str
    score: int
    players: int
    created_at: datetime
    arena: str = ""  # the arena that played it, in a league


@dataclass(frozen=True, slots=True)
class Statistics:
    """Convention statistics over games, for one player count or (players None) all of them:
    the games that left round 1 (`round_one_games` says how many others there were)."""

    players: int | None
    games_played: int
    average_round: float | None
    highest_round: int | None
    average_score: float | None
    highest_score: int | None
    round_one_games: int = 0  # games that never left round 1: not in the figures above
