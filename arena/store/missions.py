"""The path mission's state in PostgreSQL: ready flags, go and the agents' own estimates."""

from __future__ import annotations

import time
from datetime import UTC, datetime, timedelta

from arena.model.mission import LocalEstimate, MissionState
from arena.store.migrations import Connection

_MISSION = "SELECT paths_digest, go FROM mission_state WHERE id = 1"
_AGENTS = """
SELECT agent_id, ready, local_x, local_y, local_theta, local_at FROM agent_state ORDER BY agent_id
"""
_SAVE_MISSION = """
INSERT INTO mission_state (id, paths_digest, go) VALUES (1, $1, $2)
ON CONFLICT (id) DO UPDATE SET paths_digest = $1, go = $2, updated_at = now()
"""
_SAVE_AGENT = """
INSERT INTO agent_state (agent_id, ready, local_x, local_y, local_theta, local_at)
VALUES ($1, $2, $3, $4, $5, $6)
ON CONFLICT (agent_id) DO UPDATE SET ready = $2, local_x = $3, local_y = $4, local_theta = $5,
    local_at = $6, updated_at = now()
"""


def _wall(t: float) -> datetime:
    """A monotonic time as a wall-clock moment (a restart keeps the moment, not the clock)."""
    return datetime.now(UTC) - timedelta(seconds=time.monotonic() - t)


def _monotonic(at: datetime) -> float:
    """A stored moment on this process's monotonic clock."""
    return time.monotonic() - (datetime.now(UTC) - at).total_seconds()


async def load_mission_state(conn: Connection) -> MissionState | None:
    """The stored state, or None when none was ever saved."""
    mission = await conn.fetchrow(_MISSION)
    if mission is None:
        return None
    rows = await conn.fetch(_AGENTS)
    local = tuple(
        LocalEstimate(
            r["agent_id"], r["local_x"], r["local_y"], r["local_theta"], _monotonic(r["local_at"])
        )
        for r in rows
        if r["local_at"] is not None
    )
    ready = frozenset(r["agent_id"] for r in rows if r["ready"])
    return MissionState(mission["paths_digest"], ready, mission["go"], local)


async def save_mission_state(
    conn: Connection, state: MissionState, agent_ids: frozenset[int]
) -> None:
    """Write `state` for the arena's agents in one transaction (others' rows are removed)."""
    local = {e.agent_id: e for e in state.local}
    rows = []
    for agent in sorted(agent_ids):
        e = local.get(agent)
        estimate = (e.x, e.y, e.theta, _wall(e.t)) if e is not None else (None, None, None, None)
        rows.append((agent, agent in state.ready, *estimate))
    async with conn.transaction():
        await conn.execute(_SAVE_MISSION, state.paths_digest, state.go)
        await conn.execute(
            "DELETE FROM agent_state WHERE NOT agent_id = ANY($1::int[])", sorted(agent_ids)
        )
        await conn.executemany(_SAVE_AGENT, rows)
