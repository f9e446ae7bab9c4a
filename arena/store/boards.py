"""The operator's care of the boards: hide a nickname, show it again, reset a board, the log.

Each change and its log line are one transaction. The board queries (arena.store.scores) leave
out hidden nicknames and entries from before their board's last reset.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from typing import Any

from arena.store.migrations import Connection
from arena.store.models import MAX_PLAYERS, validate_nickname

LOG_ROWS = 50
MAX_WHO = 200


@dataclass(frozen=True, slots=True)
class BoardAction:
    """One line of the board log."""

    at: datetime
    action: str  # "hide", "show" or "reset"
    nickname: str | None
    players: int | None  # reset: the board (None: every board)
    by_whom: str


def _who(by_whom: str) -> str:
    if not isinstance(by_whom, str) or not 0 < len(by_whom) <= MAX_WHO:
        raise ValueError(f"who did it must be 1-{MAX_WHO} characters")
    return by_whom


async def _log(conn: Connection, action: str, nickname: str | None, players: int | None,
               by_whom: str) -> None:  # fmt: skip
    await conn.execute(
        "INSERT INTO board_log (action, nickname, players, by_whom) VALUES ($1, $2, $3, $4)",
        action, nickname, players, by_whom,
    )  # fmt: skip


async def hide_nickname(conn: Connection, nickname: str, by_whom: str) -> bool:
    """Hide `nickname` from every board; False when it was hidden already (nothing logged)."""
    clean, who = validate_nickname(nickname), _who(by_whom)
    async with conn.transaction():
        added = await conn.fetchval(
            "INSERT INTO hidden_nicknames (nickname_key, nickname, hidden_by)"
            " VALUES (lower($1), $1, $2) ON CONFLICT (nickname_key) DO NOTHING RETURNING 1",
            clean, who,
        )  # fmt: skip
        if added:
            await _log(conn, "hide", clean, None, who)
    return bool(added)


async def show_nickname(conn: Connection, nickname: str, by_whom: str) -> bool:
    """Show a hidden nickname again; False when it was not hidden."""
    clean, who = validate_nickname(nickname), _who(by_whom)
    async with conn.transaction():
        removed = await conn.fetchval(
            "DELETE FROM hidden_nicknames WHERE nickname_key = lower($1) RETURNING nickname", clean
        )
        if removed is not None:
            await _log(conn, "show", removed, None, who)
    return removed is not None


async def reset_board(conn: Connection, players: int | None, by_whom: str) -> datetime:
    """Take every entry so far off the board of `players` (None: every board); when it was."""
    if players is not None and (
        isinstance(players, bool) or not isinstance(players, int) or not 1 <= players <= MAX_PLAYERS
    ):
        raise ValueError(f"players must be 1-{MAX_PLAYERS} or none (every board)")
    who = _who(by_whom)
    async with conn.transaction():
        at: datetime = await conn.fetchval(
            "INSERT INTO board_resets (players, reset_by) VALUES ($1, $2) RETURNING reset_at",
            players, who,
        )  # fmt: skip
        await _log(conn, "reset", None, players, who)
    return at


async def board_state(conn: Connection, log_rows: int = LOG_ROWS) -> dict[str, Any]:
    """The hidden nicknames (A-Z) and the newest `log_rows` log lines (newest first)."""
    hidden = await conn.fetch(
        "SELECT nickname, hidden_at, hidden_by FROM hidden_nicknames ORDER BY nickname_key"
    )
    log = await conn.fetch(
        "SELECT at, action, nickname, players, by_whom FROM board_log ORDER BY id DESC LIMIT $1",
        log_rows,
    )
    return {
        "hidden": [dict(row) for row in hidden],
        "log": [BoardAction(**dict(row)) for row in log],
    }
