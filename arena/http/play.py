"""The player's REST API: Start (claim a robot), who am I, leave, register a nickname, the game.

`POST /api/start` binds a free robot (link up and tracked) to the browser's signed session cookie
(the same aiohttp-session cookie as the operator's); `POST /api/register` puts a nickname on the
board for the session's last finished game, `POST /api/register/decline` turns the board down for
it; `GET /api/game` is the game's public summary.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from aiohttp import web
from aiohttp_session import get_session

from arena.access.callers import PLAYER_KEY, session_tokens
from arena.access.seats import ReleaseReason, Seat, Seats
from arena.bus import GAME, GAME_RESULTS, LINK_STATE, POSES, Bus
from arena.config import ArenaConfig
from arena.jsonapi import json_error, read_json_object
from arena.store.models import GameResult, session_hash, validate_nickname

if TYPE_CHECKING:
    from arena.store import Store

_LOGGER = logging.getLogger(__name__)

MAX_BODY_BYTES = 1024
NO_GAME = "no game is configured: add a [game] table (bounds_m) to arena.toml"


def robot_free(bus: Bus, robot: str) -> bool:
    """A robot a player may claim: its link is up and the tracker sees it (not stale)."""
    link = bus.latest(LINK_STATE).get(robot)
    pose = bus.latest(POSES).get(robot)
    return link is not None and link.connected and pose is not None and not pose.stale


def _seat_body(seat: Seat) -> dict[str, Any]:
    """What a browser learns about its own seat."""
    return {"player": seat.player, "robot": seat.robot, "play": "/play"}


class PlayRoutes:
    """The player routes over the config, the bus, the seats and the store (`store()`, opened by
    its cleanup context); without `game_on` Start and the game's state are refused."""

    def __init__(
        self,
        config: ArenaConfig,
        bus: Bus,
        seats: Seats,
        store: Callable[[], Store],
        game_on: bool,
    ) -> None:
        self._config = config
        self._game_on = game_on  # a [game] is configured
        self._bus = bus
        self._seats = seats
        self._store = store

    async def start(self, request: web.Request) -> web.Response:
        """Claim a free robot for this browser (a reload keeps the one it has)."""
        if not self._game_on:
            raise json_error(web.HTTPServiceUnavailable, NO_GAME)
        seats = self._seats
        token = (await session_tokens(request)).player_token
        seat = seats.of_token(token)
        if seat is None:
            address = request.remote or "?"
            refusal = seats.refusal(address, token)
            if refusal is not None:
                if refusal.retry_after_s is None:
                    raise json_error(web.HTTPConflict, refusal.reason)
                wait = {"Retry-After": str(max(1, math.ceil(refusal.retry_after_s)))}
                raise json_error(web.HTTPTooManyRequests, refusal.reason, headers=wait)
            bus = self._bus
            robots = [r.name for r in self._config.robots]
            seat = seats.claim(robots, lambda robot: robot_free(bus, robot), address)
            if seat is None:
                busy = "; ".join(f"{robot} is {why}" for robot, why in seats.reserved().items())
                reason = "no robot free: every robot is taken, offline or not tracked"
                raise json_error(web.HTTPConflict, f"{reason} ({busy})" if busy else reason)
            session = await get_session(request)
            session[PLAYER_KEY] = seat.token
        return web.json_response(_seat_body(seat))

    async def player(self, request: web.Request) -> web.Response:
        """This browser's seat (or null) and its last finished game (or null)."""
        seats = self._seats
        token = (await session_tokens(request)).player_token
        seat = seats.of_token(token)
        finished = await self._last_game(token)
        last = None
        if finished is not None:
            result, registered = finished
            last = {
                "game_id": str(result.id),
                "score": result.score,
                "rounds_reached": result.rounds_reached,
                "registered": registered,
                "ended_by": result.ended_by,
            }
        return web.json_response(
            {"seat": None if seat is None else _seat_body(seat), "last_game": last}
        )

    async def _last_game(self, token: str | None) -> tuple[GameResult, bool] | None:
        """The last game the session of `token` finished and whether it has its nickname: from
        the seats, or (after a restart) from the store, which keeps its players' sessions
        (hashed)."""
        if token is None:
            return None
        finished = self._seats.finished(token)
        if finished is not None:
            return finished.result, self._seats.registered(str(finished.result.id))
        try:
            stored = await self._store().finished_by(session_hash(token))
        except OSError:  # StoreUnavailable: the database is away; nothing to offer now
            return None
        if stored is not None and self._seats.registered(str(stored[0].id)):
            return stored[0], True  # its one slot is taken in this process (registered, declined)
        return stored

    async def leave(self, request: web.Request) -> web.Response:
        """The player quits: their robot is released (and stopped)."""
        seats = self._seats
        seat = seats.of_token((await session_tokens(request)).player_token)
        if seat is None:
            raise json_error(web.HTTPNotFound, "no robot is bound to this browser")
        seats.release(seat, ReleaseReason.LEFT)
        return web.json_response({"released": seat.robot})

    async def register(self, request: web.Request) -> web.Response:
        """`{"nickname": ...}` for the session's last finished game; one nickname per game."""
        seats = self._seats
        finished = await self._last_game((await session_tokens(request)).player_token)
        if finished is None:
            raise json_error(web.HTTPNotFound, "this browser has no finished game to register")
        if request.content_type != "application/json":
            raise json_error(web.HTTPBadRequest, "send a JSON object as application/json")
        body = await read_json_object(request, MAX_BODY_BYTES, web.HTTPBadRequest)
        if set(body) != {"nickname"}:
            raise json_error(web.HTTPBadRequest, 'body must be {"nickname": "..."}')
        try:
            nickname = validate_nickname(body["nickname"])
        except ValueError as err:
            raise json_error(web.HTTPBadRequest, str(err)) from None
        result, registered = finished
        game_id = str(result.id)
        if registered or not seats.mark_registered(game_id):
            raise json_error(web.HTTPConflict, "this game already has its nickname")
        # The same idempotent write as at game over, now with the nickname: while the database is
        # down it waits in the outbox and lands once.
        await self._store().record_game(result, nickname)
        self._bus.publish(GAME_RESULTS, result)
        _LOGGER.info("game %s registered as %r", game_id, nickname)
        return web.json_response({"game_id": game_id, "nickname": nickname, "score": result.score})

    async def decline(self, request: web.Request) -> web.Response:
        """The player turned the board down (Back on /register): the session's last finished game
        gets no nickname, now or later (it still counts in the statistics)."""
        seats = self._seats
        token = (await session_tokens(request)).player_token
        finished = seats.finished(token)
        if finished is None:
            raise json_error(web.HTTPNotFound, "this browser has no finished game to decline")
        game_id = str(finished.result.id)
        if not seats.mark_registered(game_id):
            raise json_error(web.HTTPConflict, "this game already has its nickname")
        seats.forget_finished(token)
        try:  # and not after a restart either
            await self._store().forget_session(session_hash(str(token)))
        except OSError:  # StoreUnavailable: this process still remembers the slot as taken
            _LOGGER.warning("game %s: the decline is not stored (database away)", game_id)
        _LOGGER.info("game %s: the score was declined", game_id)
        return web.json_response({"game_id": game_id, "declined": True})

    async def game(self, request: web.Request) -> web.Response:
        """`GET /api/game`: state, round, score, players, zombies, game_id."""
        if not self._game_on:
            raise json_error(web.HTTPServiceUnavailable, NO_GAME)
        frame = self._bus.latest(GAME).get(None)
        if frame is None:
            raise json_error(web.HTTPServiceUnavailable, "the game is starting")
        return web.json_response(dict(frame.summary))


def setup_play(app: web.Application, routes: PlayRoutes) -> None:
    """Register the player routes."""
    app.router.add_post("/api/start", routes.start)
    app.router.add_get("/api/player", routes.player)
    app.router.add_post("/api/leave", routes.leave)
    app.router.add_post("/api/register", routes.register)
    app.router.add_post("/api/register/decline", routes.decline)
    app.router.add_get("/api/game", routes.game)
