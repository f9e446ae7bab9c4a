"""Every stored game, read in batches through a server-side cursor (`GET /api/games.csv`)."""

from __future__ import annotations

from collections.abc import Awaitable, Callable, Sequence
from typing import Any

from arena.store.migrations import Connection

BATCH_ROWS = 500
GAME_COLUMNS = (
    "game_id",
    "started_at",
    "ended_at",
    "players",
    "rounds_reached",
    "score",
    "robots",
    "nickname",
)

# Oldest first; a game without a registered nickname has an empty one.
_GAMES = """
SELECT g.id, g.started_at, g.ended_at, g.players, g.rounds_reached, g.score, g.robots, h.nickname
FROM games g LEFT JOIN high_scores h ON h.game_id = g.id
ORDER BY g.ended_at, g.id
"""

Rows = Sequence[Sequence[Any]]


async def each_game_batch(
    conn: Connection, write: Callable[[Rows], Awaitable[None]], batch_rows: int = BATCH_ROWS
) -> int:
    """Hand every stored game to `write`, `batch_rows` at a time (columns GAME_COLUMNS); the
    number of games. Only one batch is in memory at once, however many games there are."""
    count = 0
    # A cursor lives in a transaction; REPEATABLE READ: one consistent picture of the table.
    async with conn.transaction(isolation="repeatable_read", readonly=True):
        cursor = await conn.cursor(_GAMES)
        while rows := await cursor.fetch(batch_rows):
            await write([tuple(row.values()) for row in rows])
            count += len(rows)
    return count
