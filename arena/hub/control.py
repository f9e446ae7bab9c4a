"""Socket.IO `/control`: drive a robot from a browser; leaving or 300 ms of silence stops it.

A browser drives only the robot its session's seat holds (arena.access.seats); the operator drives any.
`/game` drives through `drive` here too, and the game loop's jolts go through `jolt`, so every
drive command a browser causes passes one place.
"""

from __future__ import annotations

import asyncio
import logging
from typing import Any

import socketio

from arena.access.auth import OperatorAuth
from arena.access.callers import Caller, caller_of
from arena.access.limits import Slot, WindowLimit
from arena.access.seats import Seats
from arena.hub import acks
from arena.model.numbers import NumberError, finite_number
from arena.robots.gateway import RobotGateway

_LOGGER = logging.getLogger(__name__)

NAMESPACE = "/control"
SILENCE_S = 0.3
COMMAND_TTL_S = 0.3
# Far beyond any wheel (the gateway clamps to the robot's maximum); larger is a broken sender.
MAX_SPEED_RAD_S = 1000.0
# What a browser may send; connect and disconnect come from python-socketio itself.
_EVENTS = frozenset({"connect", "disconnect", "drive", "stop", "emergency_stop", "resume"})
PLAYER_STOPS = 3
PLAYER_STOP_WINDOW_S = 600.0
_LOCAL = frozenset({"127.0.0.1", "::1"})  # one machine seats several players (the demo)


class ControlNamespace(socketio.AsyncNamespace):
    """`drive {robot, left, right}` events -> gateway; a silent or gone driver -> `stop`."""

    def __init__(
        self,
        gateway: RobotGateway,
        seats: Seats,
        operator: OperatorAuth,
        silence_s: float = SILENCE_S,
    ) -> None:
        """Serve `/control` for a started `gateway`, until `close`."""
        super().__init__(NAMESPACE)
        self._gateway: RobotGateway | None = gateway
        self._seats = seats
        self._operator = operator
        self.silence_s = silence_s
        self._callers: dict[str, Caller] = {}  # sid -> its session's tokens
        self._driving: dict[str, str] = {}  # sid -> robot it drives
        self._driver: dict[str, str] = {}  # robot -> sid that drove it last
        self._timers: dict[str, asyncio.TimerHandle] = {}
        self._jolted: dict[str, float] = {}  # robot -> loop time its jolt ends
        self._stops_by_seat = WindowLimit(PLAYER_STOPS, 1 << 30, PLAYER_STOP_WINDOW_S)
        self._stops_by_address = WindowLimit(PLAYER_STOPS, 1 << 30, PLAYER_STOP_WINDOW_S)
        self.silence_stops = 0

    async def on_connect(self, sid: str, environ: dict, auth: Any = None) -> None:
        """Accept anyone (the robots' states are public); keep who they are for each event."""
        self._callers[sid] = await caller_of(environ)

    def refusal(self, caller: Caller | None, robot: str) -> str | None:
        """Why `caller` may not drive `robot` (None: they may): theirs, or they are the operator."""
        if caller is None:
            return "not connected"
        if self._operator.valid(caller.operator_token):
            return None
        seat = self._seats.of_token(caller.player_token)
        if seat is None:
            return "no robot is bound to this browser: press Start on the home page"
        if seat.robot != robot:
            return f"robot {robot!r} is not yours (yours is {seat.robot!r})"
        return None

    async def on_disconnect(self, sid: str, *reason: Any) -> None:
        """The player left: their robot stops now."""
        self._callers.pop(sid, None)
        self._release(sid, "disconnected")

    async def trigger_event(self, event: Any, *args: Any) -> Any:
        """Dispatch to `on_<event>`; an unknown event is answered (its ack says why), not dropped."""
        if isinstance(event, str) and event in _EVENTS:
            return await super().trigger_event(event, *args)
        name = event[:32] if isinstance(event, str) else type(event).__name__
        return acks.refused(f"unknown event {name!r} (drive, stop, emergency_stop, resume)")

    async def on_drive(self, sid: str, data: Any = None, *extra: Any) -> dict[str, Any]:
        """Validate a drive event and pass it on; the ack says ok or why not."""
        gateway = self._gateway
        if gateway is None:
            return acks.refused("robot gateway is not running")
        if not isinstance(data, dict):
            return acks.refused("drive needs {robot, left, right}")
        robot = data.get("robot")
        if not isinstance(robot, str) or robot not in gateway.links:
            return acks.refused(f"unknown robot {str(robot)[:64]!r}")
        speeds = wheel_speeds(data)
        if isinstance(speeds, str):
            return acks.refused(speeds)
        refused = self.refusal(self._callers.get(sid), robot)
        if refused is not None:
            return acks.refused(refused)
        return self.drive(sid, robot, speeds)

    def drive(self, sid: str, robot: str, speeds: tuple[float, float]) -> dict[str, Any]:
        """Drive `robot` for the connection `sid` (already allowed to) at checked wheel speeds."""
        gateway = self._gateway
        if gateway is None:
            return acks.refused("robot gateway is not running")
        previous = self._driving.get(sid)
        if previous is not None and previous != robot:
            self._release(sid, "switched robot")
        self._driving[sid] = robot
        self._driver[robot] = sid
        self._arm(sid)
        if gateway.halted:
            return acks.refused("emergency stop in force")
        if asyncio.get_running_loop().time() < self._jolted.get(robot, 0.0):
            return acks.refused("hit: the controls are back in a moment")
        sent = gateway.drive(robot, speeds[0], speeds[1], ttl_s=COMMAND_TTL_S) is not None
        return acks.ok() if sent else acks.refused(f"robot {robot!r} is offline")

    async def on_stop(self, sid: str, data: Any = None, *extra: Any) -> dict[str, Any]:
        """The player lets go: stop the robot this connection drives, and their seat's, at once."""
        robot = self._driving.get(sid)
        self._release(sid, "stop event")
        caller = self._callers.get(sid)
        seat = self._seats.of_token(caller.player_token) if caller is not None else None
        if seat is not None:
            self.stop_robot(seat.robot)
            robot = seat.robot
        return {"ok": robot is not None}

    async def on_emergency_stop(self, sid: str, data: Any = None, *extra: Any) -> dict[str, Any]:
        """Stop everything: the operator's, or a seated player's a few times (see the module)."""
        if self._gateway is None:
            return acks.refused("robot gateway is not running")
        caller = self._callers.get(sid) or Caller()
        if self._operator.valid(caller.operator_token):
            who = f"the operator ({caller.address})"
        else:
            seat = self._seats.of_token(caller.player_token)
            if seat is None:
                return acks.refused(
                    "only the operator and seated players may stop every robot "
                    "(press stop for your own robot)"
                )
            if self._gateway.halted:
                return acks.ok(stopped=0)  # in force already: nothing to count
            refused = self._take_player_stop(seat.token, caller.address)
            if refused is not None:
                return acks.refused(refused)
            who = f"the player of {seat.robot} ({caller.address})"
        count = self._gateway.stop_all(latch=True)
        _LOGGER.warning("emergency stop by %s: %d robots stopped", who, count)
        return acks.ok(stopped=count)

    def _take_player_stop(self, seat: str, address: str | None) -> str | None:
        """Count one emergency stop of a seated player; why not, when they have used theirs."""
        by_seat = self._stops_by_seat.reserve(seat)
        by_address: Slot | float | None = None
        if address is not None and address not in _LOCAL:
            by_address = self._stops_by_address.reserve(address)
        waits = [w for w in (by_seat, by_address) if isinstance(w, float)]
        if not waits:
            return None
        if isinstance(by_seat, Slot):
            self._stops_by_seat.release(by_seat)
        if isinstance(by_address, Slot):
            self._stops_by_address.release(by_address)
        return (
            f"you have stopped every robot {PLAYER_STOPS} times in "
            f"{PLAYER_STOP_WINDOW_S / 60:g} minutes; the next in {max(waits):.0f} s "
            "(press stop for your own robot, or ask the operator)"
        )

    async def on_resume(self, sid: str, data: Any = None, *extra: Any) -> dict[str, Any]:
        """The operator lifts an emergency stop; robots stay stopped until driven again."""
        if self._gateway is None:
            return acks.refused("robot gateway is not running")
        caller = self._callers.get(sid)
        if caller is None or not self._operator.valid(caller.operator_token):
            return acks.refused("only the operator may resume (sign in at /operator)")
        self._gateway.resume()
        _LOGGER.warning("emergency stop lifted by the operator (%s)", caller.address)
        return acks.ok()

    def jolt(self, robot: str, left: float, right: float, duration_s: float) -> bool:
        """A hit felt on the robot: a drive pulse for `duration_s`; browsers wait until it ends."""
        gateway = self._gateway
        if gateway is None or robot not in gateway.links:
            return False
        self._jolted[robot] = asyncio.get_running_loop().time() + duration_s
        return gateway.drive(robot, left, right, ttl_s=duration_s) is not None

    def release(self, sid: str) -> None:
        """The connection `sid` (of any namespace) is gone: stop the robot it drove."""
        self._release(sid, "disconnected")

    def _arm(self, sid: str) -> None:
        """Restart the client's silence timer; when it fires the robot is stopped."""
        timer = self._timers.pop(sid, None)
        if timer is not None:
            timer.cancel()
        loop = asyncio.get_running_loop()
        self._timers[sid] = loop.call_later(self.silence_s, self._silent, sid)

    def _silent(self, sid: str) -> None:
        """Timer callback: the client sent nothing in time, so release its robot."""
        self._timers.pop(sid, None)
        if sid in self._driving:
            self.silence_stops += 1
            self._release(sid, "silent")

    def _release(self, sid: str, why: str) -> None:
        """Stop the robot `sid` drives, unless another browser took it over since."""
        timer = self._timers.pop(sid, None)
        if timer is not None:
            timer.cancel()
        robot = self._driving.pop(sid, None)
        if robot is None or self._driver.get(robot) != sid:
            return
        del self._driver[robot]
        if self._gateway is not None:
            self._gateway.stop_robot(robot)
        _LOGGER.debug("control %s: %s stopped (%s)", sid, robot, why)

    def stop_robot(self, robot: str) -> None:
        """Stop `robot` now (its seat was released); whoever drove it must drive again."""
        sid = self._driver.pop(robot, None)
        if sid is not None:
            self._driving.pop(sid, None)
        if self._gateway is not None and robot in self._gateway.links:
            self._gateway.stop_robot(robot)

    def close(self) -> None:
        """Stop every robot still driven from a browser; later events get "not running"."""
        for sid in list(self._driving):
            self._release(sid, "server shutdown")
        self._gateway = None


def wheel_speeds(data: dict[str, Any]) -> tuple[float, float] | str:
    """`{left, right}` as finite rad/s within MAX_SPEED_RAD_S, or the reason they are not."""
    speeds = []
    for key in ("left", "right"):
        try:
            speeds.append(finite_number(data.get(key), MAX_SPEED_RAD_S))
        except NumberError as err:
            return f"{key} {err}"
    return speeds[0], speeds[1]
