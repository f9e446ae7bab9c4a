"""The path mission's state kept in PostgreSQL: restored at start, written behind every change.

Changes are coalesced: a robot sending its own estimate ten times a second costs at most one
write per `MIN_INTERVAL_S`. While the database is away the newest state waits in memory and is
written when it is back (the API never waits on the database).
"""

from __future__ import annotations

import asyncio
import logging

from arena.model.backoff import Backoff
from arena.model.mission import Mission, MissionState
from arena.store import Store
from arena.tasks import start_task, stop_tasks

_LOGGER = logging.getLogger(__name__)

MIN_INTERVAL_S = 0.2
STOP_TIMEOUT_S = 3.0


class MissionStateKeeper:
    """Restores `mission` from `store` and keeps the store up to date with it."""

    def __init__(self, mission: Mission, store: Store, backoff: Backoff | None = None) -> None:
        self._mission = mission
        self._store = store
        self._backoff = backoff or Backoff(0.5, 10.0)
        self._wake = asyncio.Event()
        self._written: MissionState | None = None
        self._task: asyncio.Task[None] | None = None
        self._unsubscribe = lambda: None
        self.writes = 0

    async def start(self) -> None:
        """Take back the stored state (if the database answers), then follow every change."""
        try:
            stored = await self._store.load_mission_state()
        except OSError as err:  # StoreUnavailable: start with a fresh state, write it later
            _LOGGER.warning("mission state not restored, the database is away: %s", err)
            stored = None
        if stored is not None:
            self._mission.restore(stored)
            self._written = stored if stored == self._mission.state() else None
            state = self._mission.state()
            _LOGGER.info(
                "mission state restored: ready %s, go %d, %d own estimate(s)",
                sorted(state.ready) or "none",
                state.go,
                len(state.local),
            )
        self._unsubscribe = self._mission.subscribe(self._wake.set)
        self._task = start_task(self._run(), "mission-state-writer")
        self._wake.set()

    async def stop(self) -> None:
        """Stop following; write what is not written yet (bounded by STOP_TIMEOUT_S)."""
        self._unsubscribe()
        await stop_tasks(self._task)
        self._task = None
        try:
            async with asyncio.timeout(STOP_TIMEOUT_S):
                await self._write_if_changed()
        except (OSError, TimeoutError) as err:
            _LOGGER.warning("mission state not written at shutdown: %s", err)

    async def _write_if_changed(self) -> None:
        state = self._mission.state()
        if state == self._written:
            return
        await self._store.save_mission_state(state, self._mission.agent_ids)
        self._written = state
        self.writes += 1

    async def _run(self) -> None:
        while True:
            await self._wake.wait()
            self._wake.clear()
            try:
                await self._write_if_changed()
            except OSError as err:
                delay = self._backoff.next_delay()
                _LOGGER.warning("mission state not written (retry in %.1f s): %s", delay, err)
                await asyncio.sleep(delay)
                self._wake.set()
                continue
            self._backoff.reset()
            await asyncio.sleep(MIN_INTERVAL_S)
