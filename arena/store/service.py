"""The score store the app uses: pool, migrations, queries, and the outbox when the DB is down."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable
from datetime import date, datetime, time
from pathlib import Path
from typing import Any, TypeVar

import asyncpg

from arena.model.backoff import Backoff
from arena.model.mission import MissionState
from arena.store import boards, export, missions, scores
from arena.store.cluster import EmbeddedPostgres
from arena.store.errors import StoreUnavailable, is_transient
from arena.store.migrations import SQL_DIR, Connection, apply_migrations
from arena.store.models import MAX_PLAYERS, GameResult, HighScore, Statistics, validate_nickname
from arena.store.outbox import Outbox, OutboxEntry
from arena.tasks import start_task, stop_tasks

_LOGGER = logging.getLogger(__name__)
T = TypeVar("T")

OUTBOX_FILE = "outbox.jsonl"
CLUSTER_DIR = "postgres"
CONNECT_TIMEOUT = 3.0
ACQUIRE_TIMEOUT = 5.0
COMMAND_TIMEOUT = 10.0
STATUS_TIMEOUT = 1.0
WATCH_INTERVAL_S = 2.0  # how often the database is checked, so that losing it is noticed
CONFIRM_S = 1.0  # a failed check is repeated this much later before the database counts as gone
MAX_TOP = 1000


def local_midnight(today: date | None = None) -> datetime:
    """The start of the host's current calendar day, as an aware datetime ("today" scores)."""
    return datetime.combine(today or date.today(), time()).astimezone()


class Store:
    """Scores and statistics in PostgreSQL; results that cannot be written wait in the outbox."""

    def __init__(
        self,
        pool: asyncpg.Pool,
        outbox: Outbox,
        cluster: EmbeddedPostgres | None,
        backoff: Backoff,
        migrations_dir: Path,
        arena: str = "",
    ) -> None:
        """Assemble an opened store; use `Store.open`."""
        # The arena's name in a league ('' outside one): its games are stored under it, and its
        # own boards show only them.
        self.arena = arena
        self._pool = pool
        self._outbox = outbox
        self._cluster = cluster
        self._backoff = backoff
        self._migrations_dir = migrations_dir
        self._ready = False  # migrations applied
        self._down = False  # the last attempt failed: write to the outbox without trying
        self._wake = asyncio.Event()
        self._retry_task: asyncio.Task[None] | None = None
        self._watch_task: asyncio.Task[None] | None = None
        self.reachable: bool | None = None  # the watchdog's last finding (None: not yet checked)

    @classmethod
    async def open(
        cls,
        url: str | None,
        data_dir: Path,
        *,
        backoff: Backoff | None = None,
        migrations_dir: Path = SQL_DIR,
        arena: str = "",
    ) -> Store:
        """Open the store: embedded cluster when `url` is None; an unreachable `url` opens "down"."""
        data_dir = Path(data_dir)
        data_dir.mkdir(parents=True, exist_ok=True)
        outbox = await Outbox.load(data_dir / OUTBOX_FILE)
        cluster = None
        if url is None:
            cluster = EmbeddedPostgres(data_dir / CLUSTER_DIR)
            url = await cluster.start()
        try:
            pool = await asyncpg.create_pool(
                url,
                min_size=0,
                max_size=4,
                timeout=CONNECT_TIMEOUT,
                command_timeout=COMMAND_TIMEOUT,
            )
        except BaseException:
            if cluster is not None:
                await cluster.stop()
            raise
        store = cls(pool, outbox, cluster, backoff or Backoff(), migrations_dir, arena)
        try:
            await store._prepare()
        except Exception as err:
            if cluster is not None or not is_transient(err):
                await store.close()
                raise
            store._mark_down(err)
        store._retry_task = start_task(store._retry_loop(), "store-outbox-retry")
        store._watch_task = start_task(store._watch(), "store-watchdog")
        if store._down or outbox.pending:
            store._wake.set()
        return store

    @property
    def outbox_pending(self) -> int:
        """Game results waiting in the outbox for the database."""
        return self._outbox.pending

    @property
    def outbox_rejected(self) -> int:
        """Outbox lines set aside (corrupt, or refused by the database) since start-up."""
        return self._outbox.rejected

    async def close(self) -> None:
        """Stop retrying, close the pool and stop the embedded cluster (pending stays on disk)."""
        await stop_tasks(self._watch_task, self._retry_task)
        self._watch_task = self._retry_task = None
        try:
            await asyncio.wait_for(self._pool.close(), timeout=5.0)
        except (TimeoutError, OSError, asyncpg.PostgresError, asyncpg.InterfaceError):
            self._pool.terminate()
        if self._cluster is not None:
            await self._cluster.stop()

    async def database_status(self) -> str:
        """`ok` when the schema is in place and `SELECT 1` answers within a second, else `down`."""
        if not self._ready:
            self._wake.set()
            return "down"
        try:
            async with asyncio.timeout(STATUS_TIMEOUT), self._pool.acquire() as conn:
                await conn.fetchval("SELECT 1")
        except Exception as err:
            _LOGGER.debug("database status check failed: %r", err)
            return "down"
        return "ok"

    async def _watch(
        self, interval_s: float = WATCH_INTERVAL_S, confirm_s: float = CONFIRM_S
    ) -> None:
        """Check the database every few seconds; log when it goes away and when it is back.

        A failed check is looked at again `confirm_s` later before the database is reported
        gone: one answer later than STATUS_TIMEOUT (a busy machine, a stalled loop) is not a
        lost database.
        """
        while True:
            reachable = await self.database_status() == "ok"
            if not reachable and self.reachable is not False:
                await asyncio.sleep(confirm_s)
                reachable = await self.database_status() == "ok"
            if reachable != self.reachable:
                if not reachable:
                    what = "went away" if self.reachable else "is not reachable"
                    _LOGGER.error("database %s: %s", what, self._why_down())
                elif self.reachable is False:
                    _LOGGER.warning("database is reachable again")
                self.reachable = reachable
            await asyncio.sleep(interval_s)

    def _why_down(self) -> str:
        """What is known about a database that does not answer (the embedded one is checked)."""
        cluster = self._cluster
        if cluster is None:
            return "the server at the configured URL does not answer"
        # A postmaster told to stop refuses connections from the moment it marks its pid file,
        # before it exits: that is the same finding as one already gone.
        if not cluster.running or cluster.stopping:
            return f"the embedded PostgreSQL in {cluster.data_dir} is no longer running"
        return f"the embedded PostgreSQL in {cluster.data_dir} runs but does not answer"

    async def record_game(self, result: GameResult, nickname: str | None = None) -> None:
        """Store a finished game (and its high score); when the DB fails, keep it in the outbox.

        Raises ValueError for a bad nickname (before anything is written); never raises
        because the database is unavailable.
        """
        entry = OutboxEntry(result, None if nickname is None else validate_nickname(nickname))
        if not self._down:
            try:
                await self._write(entry)
                return
            except Exception as err:
                if not is_transient(err):
                    _LOGGER.error("game %s could not be written: %r", result.id, err)
                self._mark_down(err)
        await self._outbox.append(entry)
        _LOGGER.warning("game %s kept in the outbox (%d pending)", result.id, self.outbox_pending)
        self._wake.set()

    async def finished_by(self, token_hash: bytes) -> tuple[GameResult, bool] | None:
        """The stored game a session finished (by its seat token's hash) and whether it has its
        nickname; StoreUnavailable when the database is away."""
        return await self._read(lambda conn: scores.finished_by(conn, token_hash))

    async def forget_session(self, token_hash: bytes) -> None:
        """A session declined its game's board (no nickname now or after a restart);
        StoreUnavailable when the database is away."""
        await self._read(lambda conn: scores.forget_session(conn, token_hash))

    async def top_scores(
        self, players: int, limit: int = 10, today: bool = False, league: bool = False
    ) -> list[HighScore]:
        """The best `limit` high scores for a player count, all time or since local midnight, of
        this arena (of every arena of the league with `league`; outside a league, every game)."""
        if not 1 <= players <= MAX_PLAYERS:
            raise ValueError(f"players: {players} is outside 1..{MAX_PLAYERS}")
        if not 1 <= limit <= MAX_TOP:
            raise ValueError(f"limit: {limit} is outside 1..{MAX_TOP}")
        since = local_midnight() if today else None
        arena = None if league or not self.arena else self.arena
        return await self._read(lambda conn: scores.top_scores(conn, players, limit, since, arena))

    async def statistics(self, players: int | None = None, league: bool = False) -> Statistics:
        """Games played, average and highest round and score (one player count, or all)."""
        if players is not None and not 1 <= players <= MAX_PLAYERS:
            raise ValueError(f"players: {players} is outside 1..{MAX_PLAYERS}")
        arena = None if league or not self.arena else self.arena
        return await self._read(lambda conn: scores.statistics(conn, players, arena))

    async def hide_nickname(self, nickname: str, by_whom: str) -> bool:
        """Hide a nickname from every board (arena.store.boards); False if hidden already."""
        return await self._read(lambda conn: boards.hide_nickname(conn, nickname, by_whom))

    async def show_nickname(self, nickname: str, by_whom: str) -> bool:
        """Show a hidden nickname on the boards again; False if it was not hidden."""
        return await self._read(lambda conn: boards.show_nickname(conn, nickname, by_whom))

    async def reset_board(self, players: int | None, by_whom: str) -> datetime:
        """Take every entry so far off one board (players None: every board)."""
        return await self._read(lambda conn: boards.reset_board(conn, players, by_whom))

    async def board_state(self) -> dict[str, Any]:
        """The hidden nicknames and the newest lines of the board log."""
        return await self._read(boards.board_state)

    async def each_game_batch(self, write: Callable[[export.Rows], Awaitable[None]]) -> int:
        """Every stored game to `write` in batches (arena.store.export); StoreUnavailable when
        the database is away."""
        return await self._read(lambda conn: export.each_game_batch(conn, write))

    async def load_mission_state(self) -> MissionState | None:
        """The path mission's stored state (None: never saved); StoreUnavailable when away."""
        return await self._read(missions.load_mission_state)

    async def save_mission_state(self, state: MissionState, agent_ids: frozenset[int]) -> None:
        """Store the path mission's state; StoreUnavailable when the database is away."""
        await self._read(lambda conn: missions.save_mission_state(conn, state, agent_ids))

    async def _prepare(self) -> None:
        """Apply pending migrations (once per store)."""
        async with self._pool.acquire(timeout=ACQUIRE_TIMEOUT) as conn:
            await apply_migrations(conn, self._migrations_dir)
        self._ready = True

    async def _with_conn(self, work: Callable[[Connection], Awaitable[T]]) -> T:
        """Run `work` on a pooled connection, migrating first if that has not happened yet."""
        if not self._ready:
            await self._prepare()
        async with self._pool.acquire(timeout=ACQUIRE_TIMEOUT) as conn:
            return await work(conn)

    async def _read(self, work: Callable[[Connection], Awaitable[T]]) -> T:
        """A read query; a down database becomes StoreUnavailable (an OSError)."""
        try:
            return await self._with_conn(work)
        except Exception as err:
            if is_transient(err) and not isinstance(err, StoreUnavailable):
                raise StoreUnavailable(f"database unavailable: {err}") from err
            raise

    async def _write(self, entry: OutboxEntry) -> None:
        """Write one entry (idempotent: replays of the same game id change nothing)."""
        # An arena's outbox holds its own games only: stamped with its name when they are written.
        await self._with_conn(
            lambda conn: scores.record_game(conn, entry.result, entry.nickname, self.arena)
        )

    def _mark_down(self, err: BaseException) -> None:
        """Remember that the database failed; log the transition once."""
        if not self._down:
            _LOGGER.warning("database unavailable, results go to the outbox: %r", err)
        self._down = True

    async def _retry_loop(self) -> None:
        """Whenever woken: reconnect, migrate, flush the outbox; back off while it fails."""
        while True:
            await self._wake.wait()
            self._wake.clear()
            while True:
                try:
                    await self._with_conn(lambda conn: conn.execute("SELECT 1"))
                    written = await self._outbox.flush(self._write)
                except Exception as err:
                    if not is_transient(err):
                        _LOGGER.error("cannot write to the database, will retry: %s", err)
                    self._mark_down(err)
                    await asyncio.sleep(self._backoff.next_delay())
                    continue
                if self._down:
                    _LOGGER.info("database is back")
                if written:
                    _LOGGER.info("wrote %d game result(s) from the outbox", written)
                self._down = False
                self._backoff.reset()
                break
