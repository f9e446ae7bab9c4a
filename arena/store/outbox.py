"""The outbox: game results that could not be written, kept as fsynced JSON lines until they are."""

from __future__ import annotations

import asyncio
import json
import logging
import os
import uuid
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from arena.store.errors import is_transient
from arena.store.models import GameResult, validate_nickname

_LOGGER = logging.getLogger(__name__)

FORMAT_VERSION = 1


@dataclass(frozen=True, slots=True)
class OutboxEntry:
    """One pending write: a finished game and, optionally, the nickname for its high score."""

    result: GameResult
    nickname: str | None = None


def encode_entry(entry: OutboxEntry) -> str:
    """One JSON line (without the newline) for an entry."""
    result = entry.result
    return json.dumps(
        {
            "v": FORMAT_VERSION,
            "id": str(result.id),
            "started_at": result.started_at.isoformat(),
            "ended_at": result.ended_at.isoformat(),
            "players": result.players,
            "rounds_reached": result.rounds_reached,
            "score": result.score,
            "robots": list(result.robots),
            "ended_by": result.ended_by,
            "sessions": [h.hex() for h in result.sessions],
            "nickname": entry.nickname,
        },
        ensure_ascii=False,
        separators=(",", ":"),
    )


def decode_entry(line: str) -> OutboxEntry:
    """Parse and validate one outbox line; ValueError (with the reason) when it is not valid."""
    try:
        data = json.loads(line)
    except json.JSONDecodeError as err:
        raise ValueError(f"not JSON: {err}") from None
    if not isinstance(data, dict) or data.get("v") != FORMAT_VERSION:
        raise ValueError(f"not a version {FORMAT_VERSION} outbox entry")
    if not isinstance(data.get("robots"), list):
        raise ValueError("robots is not a list")
    try:
        result = GameResult(
            id=uuid.UUID(data["id"]),
            started_at=datetime.fromisoformat(data["started_at"]),
            ended_at=datetime.fromisoformat(data["ended_at"]),
            players=data["players"],
            rounds_reached=data["rounds_reached"],
            score=data["score"],
            robots=tuple(data["robots"]),
            # Lines written before these fields existed have neither.
            ended_by=data.get("ended_by", "finished"),
            sessions=tuple(bytes.fromhex(h) for h in data.get("sessions", ())),
        )
    except (KeyError, TypeError, AttributeError) as err:
        raise ValueError(f"missing or mistyped field: {err!r}") from None
    nickname = data.get("nickname")
    return OutboxEntry(result, None if nickname is None else validate_nickname(nickname))


def _fsync_dir(directory: Path) -> None:
    """Make a rename or a new file in `directory` durable."""
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _read_or_create_dir(path: Path) -> str:
    """The file's text ("" when absent, after creating its directory)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists():
        return ""
    return path.read_text(encoding="utf-8", errors="replace")


def _append_lines(path: Path, lines: list[str]) -> None:
    """Append lines to a file and fsync it (and its directory when the file is new)."""
    new = not path.exists()
    with path.open("a", encoding="utf-8") as handle:
        handle.write("".join(line + "\n" for line in lines))
        handle.flush()
        os.fsync(handle.fileno())
    if new:
        _fsync_dir(path.parent)


def _replace_lines(path: Path, lines: list[str]) -> None:
    """Atomically replace the file with `lines` (remove it when there are none)."""
    if not lines:
        if path.exists():
            path.unlink()
            _fsync_dir(path.parent)
        return
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", encoding="utf-8") as handle:
        handle.write("".join(line + "\n" for line in lines))
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


@dataclass
class Outbox:
    """The pending entries, mirrored in `path`; corrupt lines go to `<name>.rejected.jsonl`."""

    path: Path
    entries: list[OutboxEntry] = field(default_factory=list)
    rejected: int = 0
    _lock: asyncio.Lock = field(default_factory=asyncio.Lock, init=False, repr=False)

    @property
    def rejected_path(self) -> Path:
        """Where lines that can never be written are kept for a person to look at."""
        return self.path.with_name(self.path.stem + ".rejected.jsonl")

    @classmethod
    async def load(cls, path: Path) -> Outbox:
        """Read the outbox file (if any), setting corrupt lines aside instead of failing."""
        outbox = cls(path)
        text = await asyncio.to_thread(_read_or_create_dir, path)
        bad: list[str] = []
        for number, line in enumerate(text.splitlines(), start=1):
            if not line.strip():
                continue
            try:
                outbox.entries.append(decode_entry(line))
            except ValueError as err:
                _LOGGER.error("%s:%d: corrupt outbox line set aside: %s", path, number, err)
                bad.append(line)
        if bad:
            await outbox._set_aside(bad)
            await asyncio.to_thread(_replace_lines, path, [encode_entry(e) for e in outbox.entries])
        if outbox.entries:
            _LOGGER.warning("%d game result(s) pending in %s", len(outbox.entries), path)
        return outbox

    @property
    def pending(self) -> int:
        """How many entries wait to be written."""
        return len(self.entries)

    async def append(self, entry: OutboxEntry) -> None:
        """Add an entry durably (the line is fsynced before this returns)."""
        async with self._lock:
            await asyncio.to_thread(_append_lines, self.path, [encode_entry(entry)])
            self.entries.append(entry)

    async def _set_aside(self, lines: list[str]) -> None:
        """Keep lines that can never be written, verbatim, in the rejected file."""
        await asyncio.to_thread(_append_lines, self.rejected_path, lines)
        self.rejected += len(lines)

    async def flush(self, write: Callable[[OutboxEntry], Awaitable[None]]) -> int:
        """Write pending entries in order with `write`; compact the file; return how many.

        A transient failure stops the flush and propagates (what was written stays written);
        an entry the database refuses for good is set aside and the flush goes on.
        """
        snapshot = list(self.entries)
        done: list[OutboxEntry] = []
        refused: list[OutboxEntry] = []
        try:
            for entry in snapshot:
                try:
                    await write(entry)
                except Exception as err:
                    if is_transient(err):
                        raise
                    _LOGGER.error("outbox entry for game %s refused: %s", entry.result.id, err)
                    refused.append(entry)
                else:
                    done.append(entry)
        finally:
            if done or refused:
                await self._compact(done + refused, refused)
        return len(done)

    async def _compact(self, finished: list[OutboxEntry], refused: list[OutboxEntry]) -> None:
        """Drop finished entries (keeping ones appended meanwhile) and rewrite the file."""
        async with self._lock:
            if refused:
                await self._set_aside([encode_entry(e) for e in refused])
            gone = {id(e) for e in finished}
            self.entries = [e for e in self.entries if id(e) not in gone]
            lines = [encode_entry(e) for e in self.entries]
            await asyncio.to_thread(_replace_lines, self.path, lines)
