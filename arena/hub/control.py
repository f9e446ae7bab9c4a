"""Socket.IO `/control`: drive a robot from a browser; leaving or 300 ms of silence stops it."""

from __future__ import annotations

import asyncio
import logging
from typing import Any

import socketio

from arena.auth import is_operator_environ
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


class ControlNamespace(socketio.AsyncNamespace):
    """`drive {robot, left, right}` events -> gateway; a silent or gone driver -> `stop`."""

    def __init__(self, gateway: RobotGateway, silence_s: float = SILENCE_S) -> None:
        """Serve `/control` for a started `gateway`, until `close`."""
        super().__init__(NAMESPACE)
        self._gateway: RobotGateway | None = gateway
        self.silence_s = silence_s
        self._driving: dict[str, str] = {}  # sid -> robot it drives
        self._driver: dict[str, str] = {}  # robot -> sid that drove it last
        self._timers: dict[str, asyncio.TimerHandle] = {}
        self.silence_stops = 0

    async def on_connect(self, sid: str, environ: dict, auth: Any = None) -> None:
        """Accept the browser (which robot a player may drive is the game's business)."""

    async def on_disconnect(self, sid: str, *reason: Any) -> None:
        """The player left: their robot stops now."""
        self._release(sid, "disconnected")

    async def trigger_event(self, event: Any, *args: Any) -> Any:
        """Dispatch to `on_<event>`; an unknown event is answered (its ack says why), not dropped."""
        if isinstance(event, str) and event in _EVENTS:
            return await super().trigger_event(event, *args)
        name = event[:32] if isinstance(event, str) else type(event).__name__
        return {
            "ok": False,
            "error": f"unknown event {name!r} (drive, stop, emergency_stop, resume)",
        }

    async def on_drive(self, sid: str, data: Any = None, *extra: Any) -> dict[str, Any]:
        """Validate a drive event and pass it on; the ack says ok or why not."""
        gateway = self._gateway
        if gateway is None:
            return {"ok": False, "error": "robot gateway is not running"}
        if not isinstance(data, dict):
            return {"ok": False, "error": "drive needs {robot, left, right}"}
        robot = data.get("robot")
        if not isinstance(robot, str) or robot not in gateway.links:
            return {"ok": False, "error": f"unknown robot {str(robot)[:64]!r}"}
        speeds = []
        for key in ("left", "right"):
            try:
                speeds.append(finite_number(data.get(key), MAX_SPEED_RAD_S))
            except NumberError as err:
                return {"ok": False, "error": f"{key} {err}"}
        previous = self._driving.get(sid)
        if previous is not None and previous != robot:
            self._release(sid, "switched robot")
        self._driving[sid] = robot
        self._driver[robot] = sid
        self._arm(sid)
        if gateway.halted:
            return {"ok": False, "error": "emergency stop in force"}
        sent = gateway.drive(robot, speeds[0], speeds[1], ttl_s=COMMAND_TTL_S) is not None
        return {"ok": sent} if sent else {"ok": False, "error": f"robot {robot!r} is offline"}

    async def on_stop(self, sid: str, data: Any = None, *extra: Any) -> dict[str, Any]:
        """The player lets go: stop their robot at once."""
        robot = self._driving.get(sid)
        self._release(sid, "stop event")
        return {"ok": robot is not None}

    async def on_emergency_stop(self, sid: str, data: Any = None, *extra: Any) -> dict[str, Any]:
        """Anyone may stop everything (stopping is always safe); drives wait for `resume`."""
        if self._gateway is None:
            return {"ok": False, "error": "robot gateway is not running"}
        count = self._gateway.stop_all(latch=True)
        _LOGGER.warning("emergency stop from %s: %d robots stopped", sid, count)
        return {"ok": True, "stopped": count}

    async def on_resume(self, sid: str, data: Any = None, *extra: Any) -> dict[str, Any]:
        """The operator lifts an emergency stop; robots stay stopped until driven again."""
        if self._gateway is None:
            return {"ok": False, "error": "robot gateway is not running"}
        if not await is_operator_environ(self.server.get_environ(sid, namespace=NAMESPACE)):
            return {"ok": False, "error": "only the operator may resume (sign in at /operator)"}
        self._gateway.resume()
        _LOGGER.warning("emergency stop lifted by %s", sid)
        return {"ok": True}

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

    def close(self) -> None:
        """Stop every robot still driven from a browser; later events get "not running"."""
        for sid in list(self._driving):
            self._release(sid, "server shutdown")
        self._gateway = None
