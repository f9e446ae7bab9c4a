"""Socket.IO `/operator`: everything about the game for the signed-in operator, and their actions.

Connect needs the operator session (arena.access.auth); anyone else is refused. Actions, each answered by
an ack `{"ok": true, ...}` or `{"ok": false, "error": why}`: `start`, `stop`, `reset`,
`kick {player}` (a player id or a robot name), `countdown {seconds}` (0-600, or null: wait for
everyone), `difficulty {level}` (easy, normal, hard), `emergency_stop`, `resume`,
`refresh_world {camera}` (omit camera: every camera), `watch {robot}` and `unwatch {robot}` (that
robot's video through the relay: `frame`, `camera_info`, `video`). Pushes (arena.hub.game_push): `snapshot`
on connect, then `game`, `events`, `world`, `camera`, `links`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import socketio

from arena.access.auth import OperatorAuth
from arena.access.callers import Caller, caller_of
from arena.bus import GAME_COMMANDS, Bus, GameAction, GameCommand, Unsubscribe
from arena.hub import acks
from arena.robots.gateway import RobotGateway

_LOGGER = logging.getLogger(__name__)

NAMESPACE = "/operator"
DIFFICULTIES = ("easy", "normal", "hard")  # arena.game.settings.Difficulty (a test pins them)
MAX_COUNTDOWN_S = 600.0
_GAME_ACTIONS = frozenset({GameAction.START, GameAction.STOP, GameAction.RESET})
_ACTIONS = _GAME_ACTIONS | {
    "kick",
    "countdown",
    "difficulty",
    "emergency_stop",
    "resume",
    "refresh_world",
    "watch",
    "unwatch",
}


def countdown_value(data: Any) -> float | str | None:
    """The seconds of `{seconds}` (None: wait for everyone), or why they are not valid."""
    if not isinstance(data, dict) or set(data) != {"seconds"}:
        return "countdown needs {seconds: 0-600 or null}"
    value = data["seconds"]
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        return "seconds must be a number or null"
    if (isinstance(value, float) and not math.isfinite(value)) or not 0 <= value <= MAX_COUNTDOWN_S:
        return f"seconds must be within 0-{MAX_COUNTDOWN_S:g}"
    return float(value)


class OperatorNamespace(socketio.AsyncNamespace):
    """The operator console's connection."""

    def __init__(
        self,
        bus: Bus,
        auth: OperatorAuth,
        gateway: RobotGateway,
        cameras: Mapping[str, Any],
        watch: Callable[[str, str, str], Unsubscribe],
        robots: Sequence[str],
        snapshot: Callable[[], dict[str, Any]],
    ) -> None:
        """`cameras`: camera tasks by name (refresh_world); `watch`: the video relay's;
        `snapshot()`: the state on connect."""
        super().__init__(NAMESPACE)
        self._bus = bus
        self._auth = auth
        self._gateway = gateway
        self._cameras = cameras
        self._snapshot = snapshot
        self._watch = watch
        self._robots = frozenset(robots)
        self._callers: dict[str, Caller] = {}
        self._watching: dict[tuple[str, str], Unsubscribe] = {}  # (sid, robot) -> unwatch

    async def on_connect(self, sid: str, environ: dict, auth: Any = None) -> None:
        """Only the signed-in operator; the console then gets everything there is."""
        caller = await caller_of(environ)
        if not self._auth.valid(caller.operator_token):
            raise socketio.exceptions.ConnectionRefusedError(
                "operator login required (POST /api/operator/login)"
            )
        self._callers[sid] = caller
        await self.emit("snapshot", self._snapshot(), to=sid)

    async def on_disconnect(self, sid: str, *reason: Any) -> None:
        """Forget the connection and stop its videos."""
        self._callers.pop(sid, None)
        for key in [key for key in self._watching if key[0] == sid]:
            self._watching.pop(key)()

    async def trigger_event(self, event: Any, *args: Any) -> Any:
        """Check the session on every action (a logout ends the console's powers at once)."""
        if event in ("connect", "disconnect"):
            return await super().trigger_event(event, *args)
        sid = args[0] if args else None
        caller = self._callers.get(sid) if isinstance(sid, str) else None
        if caller is None or not self._auth.valid(caller.operator_token):
            return acks.refused("operator login required")
        if not isinstance(event, str) or event not in _ACTIONS:
            name = event[:32] if isinstance(event, str) else type(event).__name__
            return acks.refused(f"unknown action {name!r} ({', '.join(sorted(_ACTIONS))})")
        data = args[1] if len(args) > 1 else None
        if event in _GAME_ACTIONS:
            return self._command(GameAction(event))
        return await getattr(self, f"on_{event}")(sid, data)

    def _command(self, action: GameAction, value: Any = None) -> dict[str, Any]:
        """Hand a checked command to the game loop (applied at its next tick)."""
        self._bus.publish(GAME_COMMANDS, GameCommand(action, None, value))
        _LOGGER.info("operator: %s %r", action, value)
        return acks.ok()

    async def on_kick(self, sid: str, data: Any) -> dict[str, Any]:
        """Remove a player from the game; their robot is released and stopped."""
        who = data.get("player") if isinstance(data, dict) and set(data) == {"player"} else None
        if not isinstance(who, str) or not 0 < len(who) <= 64:
            return acks.refused("kick needs {player: <player id or robot name>}")
        return self._command(GameAction.KICK, who)

    async def on_countdown(self, sid: str, data: Any) -> dict[str, Any]:
        """Set the lobby countdown (from the first ready player to the start)."""
        value = countdown_value(data)
        if isinstance(value, str):
            return acks.refused(value)
        return self._command(GameAction.COUNTDOWN, value)

    async def on_difficulty(self, sid: str, data: Any) -> dict[str, Any]:
        """Set the difficulty (from the next round on)."""
        level = data.get("level") if isinstance(data, dict) and set(data) == {"level"} else None
        if level not in DIFFICULTIES:
            return acks.refused(f"difficulty needs {{level: {'|'.join(DIFFICULTIES)}}}")
        return self._command(GameAction.DIFFICULTY, level)

    async def on_emergency_stop(self, sid: str, data: Any) -> dict[str, Any]:
        """Stop every robot; drives are refused until `resume`."""
        count = self._gateway.stop_all(latch=True)
        _LOGGER.warning(
            "emergency stop by the operator (%s, console): %d robots stopped",
            self._address(sid),
            count,
        )
        return acks.ok(stopped=count)

    async def on_resume(self, sid: str, data: Any) -> dict[str, Any]:
        """Lift the emergency stop."""
        self._gateway.resume()
        _LOGGER.warning("emergency stop lifted by the operator (%s, console)", self._address(sid))
        return acks.ok()

    def _address(self, sid: str) -> str | None:
        caller = self._callers.get(sid)
        return caller.address if caller is not None else None

    def _robot(self, data: Any) -> str | None:
        """The configured robot named by `{robot}`, or None."""
        robot = data.get("robot") if isinstance(data, dict) and set(data) == {"robot"} else None
        return robot if isinstance(robot, str) and robot in self._robots else None

    async def on_watch(self, sid: str, data: Any) -> dict[str, Any]:
        """Send this console a robot's video (until `unwatch` or disconnect)."""
        robot = self._robot(data)
        if robot is None:
            return acks.refused("watch needs {robot: <a configured robot>}")
        if (sid, robot) not in self._watching:
            self._watching[(sid, robot)] = self._watch(robot, sid, NAMESPACE)
        return acks.ok()

    async def on_unwatch(self, sid: str, data: Any) -> dict[str, Any]:
        """Stop a robot's video for this console."""
        robot = self._robot(data)
        unwatch = self._watching.pop((sid, robot), None) if robot is not None else None
        if unwatch is None:
            return acks.refused("not watching that robot")
        unwatch()
        return acks.ok()

    async def on_refresh_world(self, sid: str, data: Any) -> dict[str, Any]:
        """Re-estimate the world frame of one camera (or of every camera)."""
        name = data.get("camera") if isinstance(data, dict) else None
        if data is not None and not isinstance(name, str):
            return acks.refused("refresh_world takes nothing or {camera: <name>}")
        if name is not None and name not in self._cameras:
            return acks.refused(f"no camera named {name[:64]!r}")
        names = [name] if name is not None else list(self._cameras)
        for camera in names:
            self._cameras[camera].refresh_world()
        return acks.ok(cameras=names)
