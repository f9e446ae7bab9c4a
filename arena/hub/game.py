"""Socket.IO `/game`: a player's own game. Connect needs a session whose seat holds a robot.

Browser -> server (each answered by an ack `{"ok": true}` or `{"ok": false, "error": why}`):
`drive {left, right}` (rad/s, with the /control ttl and silence stop), `stop`, `fire` (a tap) or
`fire {held: bool}`, `ready` or `ready {ready: bool}`, `leave`. Every client has a message budget
(`RATE_HZ`, burst `BURST`); past it messages are refused, and a client with `FLOOD_LIMIT` refusals
(forgiven at `STRIKE_DRAIN_HZ`) is disconnected.
Server -> browser (emitted by arena.hub.game_push): `welcome`, `snapshot`, `events`, `game_over`,
`camera`, `released`; and from the video relay (arena.hub.relay) the robot's `frame`s (ack each),
`camera_info` and `video` status, from connect until the seat is released.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import socketio

from arena.access.callers import caller_of
from arena.access.seats import ReleaseReason, Seat, Seats
from arena.bus import GAME, GAME_COMMANDS, Bus, GameAction, GameCommand, Unsubscribe
from arena.hub import acks
from arena.hub.control import ControlNamespace, wheel_speeds
from arena.model.rate import TokenBucket

_LOGGER = logging.getLogger(__name__)

NAMESPACE = "/game"
RATE_HZ = 80.0  # messages a second a client may send, sustained (a browser at 60 Hz fits)
BURST = 80.0
FLOOD_LIMIT = 120  # refused messages (draining at STRIKE_DRAIN_HZ) that get a client dropped
STRIKE_DRAIN_HZ = 10.0
MAX_KEYS = 4  # an input object has at most this many keys
_EVENTS = frozenset({"drive", "stop", "fire", "ready", "leave"})


@dataclass
class _Budget:
    """A client's messages, and its strikes: refused messages, forgiven slowly."""

    messages: TokenBucket
    at: float
    strikes: float = 0.0


def _flag(data: Any, key: str) -> bool | str | None:
    """None for no payload, the bool `data[key]`, or a reason string when it is neither."""
    if data is None:
        return None
    if isinstance(data, dict) and set(data) <= {key} and isinstance(data.get(key, True), bool):
        return bool(data.get(key, True))
    return f"send nothing or {{{key!r}: true|false}}"


class GameNamespace(socketio.AsyncNamespace):
    """Player input in; the pushes go out through the game broadcaster (`on_join`)."""

    def __init__(
        self,
        bus: Bus,
        seats: Seats,
        control: ControlNamespace,
        on_join: Callable[[str, Seat], Any],
        watch: Callable[[str, str, str], Unsubscribe],
        clock: Callable[[], float],
    ) -> None:
        """Serve `/game`; `on_join(sid, seat)` sends a new connection its welcome and
        `watch(robot, sid, namespace)` (arena.hub.relay) its robot's video until unsubscribed."""
        super().__init__(NAMESPACE)
        self._bus = bus
        self._seats = seats
        self._control = control
        self._on_join = on_join
        self._watch = watch
        self._clock = clock
        self._seat_of: dict[str, Seat] = {}
        self._unwatch: dict[str, Unsubscribe] = {}  # sid -> stop its video
        self._unsubscribe = seats.on_release(self._released)
        self._budgets: dict[str, _Budget] = {}
        self.dropped_floods = 0
        self.refused = 0

    def seat(self, sid: str) -> Seat | None:
        """The live seat of a connection (None once it was released)."""
        seat = self._seat_of.get(sid)
        return seat if seat is not None and self._seats.of_token(seat.token) is seat else None

    async def on_connect(self, sid: str, environ: dict, auth: Any = None) -> None:
        """Only a browser whose session holds a robot may play; `auth` `{video: false}`: a
        client that does not want its robot's video."""
        caller = await caller_of(environ)
        seat = self._seats.of_token(caller.player_token)
        if seat is None:
            self.refused += 1
            raise socketio.exceptions.ConnectionRefusedError(
                "no robot is bound to this browser: press Start on the home page"
            )
        self._seat_of[sid] = seat
        now = self._clock()
        self._budgets[sid] = _Budget(TokenBucket(RATE_HZ, BURST, now), now)
        self._seats.attach(seat, sid)
        await self.enter_room(sid, "players")
        await self._on_join(sid, seat)
        # A client that does not show the video (a bot) says so: the relay then pulls nobody's
        # camera for it, and a simulated one renders nothing.
        if not (isinstance(auth, dict) and auth.get("video") is False):
            self._unwatch[sid] = self._watch(seat.robot, sid, NAMESPACE)

    async def on_disconnect(self, sid: str, *reason: Any) -> None:
        """The browser left: its robot stops now; the seat waits for it (arena.access.seats.GRACE_S)."""
        seat = self._seat_of.pop(sid, None)
        self._budgets.pop(sid, None)
        self._stop_video(sid)
        self._control.release(sid)
        if seat is not None:
            self._seats.detach(seat, sid)

    def _stop_video(self, sid: str) -> None:
        unwatch = self._unwatch.pop(sid, None)
        if unwatch is not None:
            unwatch()

    def _released(self, seat: Seat, reason: ReleaseReason) -> None:
        """A released seat's browser no longer sees the robot's camera (someone else may)."""
        for sid in list(seat.sids):
            self._stop_video(sid)

    def close(self) -> None:
        """Stop listening to the seats and every video."""
        self._unsubscribe()
        for sid in list(self._unwatch):
            self._stop_video(sid)

    async def trigger_event(self, event: Any, *args: Any) -> Any:
        """Budget first, then only the known events; an unknown one is answered, not dropped."""
        if event in ("connect", "disconnect"):
            return await super().trigger_event(event, *args)
        sid = args[0] if args else None
        if not isinstance(sid, str) or not await self._within_budget(sid):
            return acks.refused("too many messages: slow down")
        if not isinstance(event, str) or event not in _EVENTS:
            name = event[:32] if isinstance(event, str) else type(event).__name__
            return acks.refused(f"unknown event {name!r} ({', '.join(sorted(_EVENTS))})")
        data = args[1] if len(args) > 1 else None
        if len(args) > 2:
            return acks.refused("one payload per message")
        if isinstance(data, dict) and len(data) > MAX_KEYS:
            return acks.refused("too many keys")
        seat = self.seat(sid)
        if seat is None:
            return acks.refused("your robot was released (the game is over): Start again")
        return await getattr(self, f"on_{event}")(sid, seat, data)

    async def _within_budget(self, sid: str) -> bool:
        """Spend one message of the client's budget; a client far over it is disconnected."""
        budget = self._budgets.get(sid)
        if budget is None:
            return False
        now = self._clock()
        elapsed, budget.at = now - budget.at, now
        budget.strikes = max(0.0, budget.strikes - elapsed * STRIKE_DRAIN_HZ)
        if budget.messages.take(now) == 0.0:
            return True
        budget.strikes += 1.0
        if budget.strikes >= FLOOD_LIMIT:
            self.dropped_floods += 1
            _LOGGER.warning("/game client %s floods: disconnected", sid)
            self._budgets.pop(sid, None)
            await self.disconnect(sid)
        return False

    async def on_drive(self, sid: str, seat: Seat, data: Any) -> dict[str, Any]:
        """Drive the seat's own robot (never another: the robot comes from the seat)."""
        if not isinstance(data, dict) or not set(data) <= {"left", "right"}:
            return acks.refused("drive needs {left, right} in rad/s")
        speeds = wheel_speeds(data)
        if isinstance(speeds, str):
            return acks.refused(speeds)
        out = self._out_reason(seat)
        if out is not None:
            return acks.refused(out)
        return self._control.drive(sid, seat.robot, speeds)

    async def on_stop(self, sid: str, seat: Seat, data: Any) -> dict[str, Any]:
        """Let go of the robot: it stops now."""
        self._control.release(sid)
        return acks.ok()

    async def on_fire(self, sid: str, seat: Seat, data: Any) -> dict[str, Any]:
        """Pull (a tap, or held until `{held: false}`) the trigger."""
        held = _flag(data, "held")
        if isinstance(held, str):
            return acks.refused(held)
        self._bus.publish(GAME_COMMANDS, GameCommand(GameAction.FIRE, seat.player, held))
        return acks.ok()

    async def on_ready(self, sid: str, seat: Seat, data: Any) -> dict[str, Any]:
        """Ready (or not) in the lobby."""
        ready = _flag(data, "ready")
        if isinstance(ready, str):
            return acks.refused(ready)
        if ready is not False:
            self._seats.mark_ready(seat)
        self._bus.publish(
            GAME_COMMANDS, GameCommand(GameAction.READY, seat.player, ready is not False)
        )
        return acks.ok()

    async def on_leave(self, sid: str, seat: Seat, data: Any) -> dict[str, Any]:
        """The player quits: the robot is released and stopped."""
        self._seats.release(seat, ReleaseReason.LEFT)
        return acks.ok()

    def _out_reason(self, seat: Seat) -> str | None:
        """Why the seat's player may not drive now (out of a running game), or None."""
        frame = self._bus.latest(GAME).get(None)
        if frame is None:
            return None
        for row in frame.snapshot.get("players", ()):
            if (
                row.get("id") == seat.player
                and row.get("out")
                and frame.summary["state"] == "running"
            ):
                return f"you are out ({row['out']})"
        return None
