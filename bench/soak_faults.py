"""The soak's four faults, each run once mid-game, and what each one did (for bench/soak.py).

A robot's link cut for 5 s and the overhead stream cut for 3 s are done by the server process
(bench/soak_server.py, asked on its stdin); PostgreSQL is stopped here for 20 s across a game's
end; a browser player's page is reloaded here. Each waits for a game to be running first and
reports from what the operator console and the `/state` client saw.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

import aiohttp
import asyncpg

from arena.store.cluster import EmbeddedPostgres
from bench.soak_clients import Players, Watcher

POLL_S = 0.2
DB_DOWN_S = 20.0
END_WITHIN_S = 10.0  # the game should end this soon after the database stopped ...
# ... so it waits for a game at least this far along (half its players out) to stop it.
NEAR_END_WAIT_S = 90.0


@dataclass
class SoakRun:
    """The running soak, as the faults need it."""

    base_url: str
    http: aiohttp.ClientSession
    cluster: EmbeddedPostgres
    operator: Watcher
    state: Watcher
    players: Players
    command: Callable[[dict[str, Any]], Awaitable[dict[str, Any]]]  # ask the server process
    t0: float = field(default_factory=time.monotonic)

    async def get(self, path: str) -> dict[str, Any] | None:
        """GET a JSON page of the server (None when it does not answer 200 within 2 s)."""
        try:
            async with asyncio.timeout(2.0), self.http.get(self.base_url + path) as response:
                return await response.json() if response.status == 200 else None
        except (aiohttp.ClientError, TimeoutError, ValueError):
            return None

    async def running_game(
        self, accept: Callable[[dict[str, Any]], bool] = lambda g: True, timeout_s: float = 180.0
    ) -> dict[str, Any]:
        """The game summary once a game runs and `accept(game)` holds."""
        async with asyncio.timeout(timeout_s):
            while True:
                game = await self.get("/api/game")
                if game is not None and game["state"] == "running" and accept(game):
                    return game
                await asyncio.sleep(POLL_S)

    def events_since(self, t: float, kind: str) -> list[tuple[float, dict[str, Any]]]:
        """The operator console's events of type `kind` that arrived after `t`."""
        return [(at, e) for at, e in self.operator.events if at >= t and e["type"] == kind]

    async def event(
        self, t: float, kind: str, match: Callable[[dict[str, Any]], bool], timeout_s: float
    ) -> tuple[float, dict[str, Any]] | None:
        """The first `kind` event after `t` that `match`es, waiting up to `timeout_s`."""
        end = time.monotonic() + timeout_s
        while True:
            found = [(at, e) for at, e in self.events_since(t, kind) if match(e)]
            if found or time.monotonic() > end:
                return found[0] if found else None
            await asyncio.sleep(POLL_S)


def _after(at: float | None, t: float) -> float | None:
    """Seconds from `t` to `at`, rounded (None when it never came)."""
    return None if at is None else round(at - t, 3)


async def _went_on(run: SoakRun, game_id: str) -> dict[str, Any]:
    """Whether the game the fault hit is still on (or ended by itself: a game_over, not a stop)."""
    now = await run.get("/api/game")
    return {
        "game_state_after": now and now["state"],
        "same_game": bool(now) and now["game_id"] == game_id,
    }


async def robot_link(run: SoakRun, seconds: float = 5.0) -> dict[str, Any]:
    """Cut a bot's robot link for `seconds`: its player is frozen, then resumes; the game goes on."""
    browsers = {p.robot for p in run.players.now.values()}
    game = await run.running_game(
        lambda g: any(p["alive"] and p["robot"] not in browsers for p in g["players"])
    )
    robot = next(p["robot"] for p in game["players"] if p["alive"] and p["robot"] not in browsers)
    t = time.monotonic()
    reply = await run.command({"fault": "robot_link", "robot": robot, "seconds": seconds})
    player = reply.get("player")
    frozen = await run.event(t, "player_frozen", lambda e: e["player"] == player, 5.0)
    resumed = await run.event(t, "player_resumed", lambda e: e["player"] == player, 15.0)
    return {
        "robot": robot,
        "cut_s": seconds,
        "server": reply,
        "console_frozen_after_s": _after(frozen and frozen[0], t),
        "console_resumed_after_s": _after(resumed and resumed[0], t),
    } | await _went_on(run, game["game_id"])


async def overhead(run: SoakRun, seconds: float = 3.0) -> dict[str, Any]:
    """Cut the overhead camera's stream: the console is told, poses stop and come back."""
    game = await run.running_game()
    t = time.monotonic()
    reply = await run.command({"fault": "overhead", "seconds": seconds})
    back = time.monotonic()
    try:
        poses: float | None = await _first_after(
            lambda: [at for at, _ in run.state.poses], back, 15
        )
    except TimeoutError:
        poses = None
    with contextlib.suppress(TimeoutError):  # and the camera's status is told once more
        await _first_after(lambda: [at for at, _ in run.operator.cameras], back, 20.0)
    statuses = [(round(at - t, 2), c["status"]) for at, c in run.operator.cameras if at >= t]
    before = [at for at, _ in run.state.poses if at < t]
    return {
        "cut_s": seconds,
        "server": reply,
        "console_camera_statuses": statuses,
        "console_last_pose_before_s": _after(before[-1] if before else None, t),
        "console_poses_back_after_s": _after(poses, back),
    } | await _went_on(run, game["game_id"])


async def _first_after(times: Callable[[], list[float]], t: float, timeout_s: float) -> float:
    """The first of `times()` after `t`, waiting up to `timeout_s` (TimeoutError)."""
    async with asyncio.timeout(timeout_s):
        while not (later := [at for at in times() if at > t]):  # noqa: ASYNC110 (another task's list)
            await asyncio.sleep(POLL_S)
    return later[0]


async def database(run: SoakRun, down_s: float = DB_DOWN_S) -> dict[str, Any]:
    """Stop PostgreSQL for `down_s` across a game's end: its row lands once after the restart."""
    try:
        game = await run.running_game(_half_out, NEAR_END_WAIT_S)
    except TimeoutError:
        game = await run.running_game()
    game_id = game["game_id"]
    t = time.monotonic()
    await run.cluster.stop()
    health: list[dict[str, Any]] = []
    try:
        ended = await run.event(t, "game_over", lambda e: e["game_id"] == game_id, END_WITHIN_S)
        ended_by = "itself"
        if ended is None:  # not over yet: the operator ends it, as the console's Stop does
            ended_by = "operator stop"
            await run.operator.sio.call("stop", namespace="/operator", timeout=5)
            ended = await run.event(t, "game_over", lambda e: e["game_id"] == game_id, 10.0)
        while time.monotonic() < t + down_s:
            if (h := await run.get("/health")) is not None:
                health.append(h)
            await asyncio.sleep(1.0)
    finally:
        await run.cluster.start()
    restarted = time.monotonic()
    landed = None
    async with asyncio.timeout(120):
        while landed is None:
            h = await run.get("/health")
            if h is not None and h["outbox_pending"] == 0 and await _rows(run, game_id) >= 1:
                landed = time.monotonic()
            await asyncio.sleep(POLL_S)
    return {
        "down_s": round(restarted - t, 2),
        "game_id": game_id,
        "ended_by": ended_by,
        "ended_after_stop_s": _after(ended and ended[0], t),
        "health_database_while_down": sorted({h["database"] for h in health}),
        "outbox_pending_max": max((h["outbox_pending"] for h in health), default=None),
        "landed_after_restart_s": _after(landed, restarted),
        "rows_for_game": await _rows(run, game_id),
    }


def _half_out(game: dict[str, Any]) -> bool:
    """At least half the game's players are out: its end is near."""
    players = game["players"]
    return len(players) >= 2 and sum(not p["alive"] for p in players) * 2 >= len(players)


async def _rows(run: SoakRun, game_id: str) -> int:
    """How many rows the games table holds for `game_id` (-1: the database did not answer)."""
    try:
        conn = await asyncpg.connect(run.cluster.dsn(), timeout=2)
    except (OSError, asyncpg.PostgresError, TimeoutError):
        return -1
    try:
        return int(await conn.fetchval("SELECT count(*) FROM games WHERE id = $1::uuid", game_id))
    finally:
        await conn.close()


async def reload(run: SoakRun) -> dict[str, Any]:
    """Reload a browser player's page mid-game: the same robot, the same game, back in play."""

    def seated() -> Any:
        return next((p for p in run.players.now.values() if p.robot in alive), None)

    while True:
        game = await run.running_game()
        alive = {p["robot"] for p in game["players"] if p["alive"]}
        if (player := seated()) is not None and player.welcome is not None:
            break
        await asyncio.sleep(POLL_S)
    t = time.monotonic()
    result = await player.reload()
    back = await run.event(t, "player_back", lambda e: e["player"] == player.player, 10.0)
    return (
        result
        | {
            "game_id_before": game["game_id"],
            "player_back_after_s": _after(back and back[0], t),
        }
        | await _went_on(run, game["game_id"])
    )


FAULTS: dict[str, Callable[[SoakRun], Awaitable[dict[str, Any]]]] = {
    "robot_link": robot_link,
    "overhead": overhead,
    "database": database,
    "reload": reload,
}
