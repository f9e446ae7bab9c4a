"""Score queries: record a game, register its high score, top N, statistics. Parameters only."""

from __future__ import annotations

import uuid
from datetime import datetime

from arena.store.migrations import Connection
from arena.store.models import GameResult, HighScore, Statistics, validate_nickname

_INSERT_GAME = """
INSERT INTO games (id, started_at, ended_at, players, rounds_reached, score, robots, arena, ended_by)
VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9)
ON CONFLICT (id) DO NOTHING
"""

_INSERT_SESSIONS = """
INSERT INTO game_sessions (token_hash, game_id)
SELECT unnest($1::bytea[]), $2
ON CONFLICT (token_hash) DO NOTHING
"""

# The game a session finished, and whether it has its nickname already.
_FINISHED_BY = """
SELECT g.id, g.started_at, g.ended_at, g.players, g.rounds_reached, g.score, g.robots,
       g.ended_by, h.id IS NOT NULL AS registered
FROM game_sessions s JOIN games g ON g.id = s.game_id
LEFT JOIN high_scores h ON h.game_id = g.id
WHERE s.token_hash = $1
"""

# Score, player count and time come from the game row, so the board always matches `games`;
# created_at is when the game ended, so a result replayed from the outbox keeps its day.
_INSERT_HIGH_SCORE = """
INSERT INTO high_scores (game_id, nickname, score, players, created_at, arena)
SELECT id, $2, score, players, ended_at, arena FROM games WHERE id = $1
ON CONFLICT (game_id) DO NOTHING
RETURNING id
"""

# A board leaves out hidden nicknames and the entries from before its last reset (003_boards).
_TOP = """
SELECT h.id, h.game_id, h.nickname, h.score, h.players, h.created_at, h.arena
FROM high_scores h
WHERE h.players = $1 AND ($3::timestamptz IS NULL OR h.created_at >= $3)
  AND ($4::text IS NULL OR h.arena = $4)
  AND h.created_at > coalesce(
        (SELECT max(r.reset_at) FROM board_resets r WHERE r.players = $1 OR r.players IS NULL),
        '-infinity')
  AND NOT EXISTS (SELECT 1 FROM hidden_nicknames x WHERE x.nickname_key = lower(h.nickname))
ORDER BY h.score DESC, h.created_at, h.id
LIMIT $2
"""

# A game that never left round 1 (a try, a robot that fell over at the start) is left out of the
# figures, as the earlier system's statistics did; how many there were is counted apart.
_STATISTICS = """
SELECT count(*) FILTER (WHERE rounds_reached > 1) AS games_played,
       (avg(rounds_reached) FILTER (WHERE rounds_reached > 1))::float8 AS average_round,
       max(rounds_reached) FILTER (WHERE rounds_reached > 1) AS highest_round,
       (avg(score) FILTER (WHERE rounds_reached > 1))::float8 AS average_score,
       max(score) FILTER (WHERE rounds_reached > 1) AS highest_score,
       count(*) FILTER (WHERE rounds_reached <= 1) AS round_one_games
FROM games
WHERE ($1::smallint IS NULL OR players = $1) AND ($2::text IS NULL OR arena = $2)
"""


async def insert_game(conn: Connection, result: GameResult, arena: str = "") -> bool:
    """Insert a finished game of `arena`; False when that game id is already stored (a replay)."""
    status = await conn.execute(
        _INSERT_GAME,
        result.id,
        result.started_at,
        result.ended_at,
        result.players,
        result.rounds_reached,
        result.score,
        list(result.robots),
        arena,
        result.ended_by,
    )
    if result.sessions:
        await conn.execute(_INSERT_SESSIONS, list(result.sessions), result.id)
    return status == "INSERT 0 1"


async def finished_by(conn: Connection, token_hash: bytes) -> tuple[GameResult, bool] | None:
    """The stored game the session of `token_hash` finished, and whether it has its nickname;
    None when that session finished none."""
    row = await conn.fetchrow(_FINISHED_BY, token_hash)
    if row is None:
        return None
    fields = dict(row)
    registered = bool(fields.pop("registered"))
    fields["robots"] = tuple(fields["robots"])
    return GameResult(**fields), registered


async def forget_session(conn: Connection, token_hash: bytes) -> None:
    """The session of `token_hash` turned its game's board down: it may not register it later."""
    await conn.execute("DELETE FROM game_sessions WHERE token_hash = $1", token_hash)


async def register_score(conn: Connection, game_id: uuid.UUID, nickname: str) -> bool:
    """Put a stored game on the board under `nickname`; False when it already has an entry."""
    clean = validate_nickname(nickname)
    exists = await conn.fetchval("SELECT 1 FROM games WHERE id = $1", game_id)
    if not exists:
        raise LookupError(f"no game {game_id} to register a score for")
    return await conn.fetchval(_INSERT_HIGH_SCORE, game_id, clean) is not None


async def record_game(
    conn: Connection, result: GameResult, nickname: str | None, arena: str = ""
) -> None:
    """Store a game of `arena` and (with a nickname) its high score, atomically and idempotently."""
    async with conn.transaction():
        await insert_game(conn, result, arena)
        if nickname is not None:
            await register_score(conn, result.id, nickname)


async def top_scores(
    conn: Connection,
    players: int,
    limit: int = 10,
    since: datetime | None = None,
    arena: str | None = None,
) -> list[HighScore]:
    """The best `limit` entries for a player count, optionally only those at/after `since`, of
    one arena (None: every arena of the league)."""
    if limit < 1:
        raise ValueError(f"limit must be at least 1, not {limit}")
    rows = await conn.fetch(_TOP, players, limit, since, arena)
    return [HighScore(**dict(row)) for row in rows]


async def statistics(
    conn: Connection, players: int | None = None, arena: str | None = None
) -> Statistics:
    """Games played, average and highest round and score (for one player count or all, of one
    arena or of every one), of the games that left round 1; `round_one_games` counts the others."""
    row = await conn.fetchrow(_STATISTICS, players, arena)
    assert row is not None  # an aggregate always has one row
    return Statistics(players=players, **dict(row))
