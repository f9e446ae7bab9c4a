"""The game loop: the pure rules driven at a fixed rate from the bus, their events applied.

Each tick reads the latest tracked poses and link states from the bus and the commands that came
since the last tick, calls `step`, and publishes a `GameFrame`. It never awaits: jolts go to the
robots as drive pulses, and a finished game is written to the store by a task of its own.
Ticks are scheduled on absolute deadlines; a tick that comes too late is counted and the missed
deadlines are skipped, not run in a burst.
"""

from __future__ import annotations

import asyncio
import logging
import math
import secrets
import time
import uuid
from collections.abc import Awaitable, Callable, Mapping
from dataclasses import dataclass, replace
from datetime import UTC, datetime, timedelta
from typing import TYPE_CHECKING, Any

from arena.access.seats import ReleaseReason, Seats
from arena.bus import (
    GAME,
    GAME_COMMANDS,
    GAME_RESULTS,
    GAME_WORLD,
    LINK_STATE,
    POSES,
    Bus,
    GameAction,
    GameCommand,
    GameFrame,
)
from arena.config import RobotConfig
from arena.game.events import Event, GameOver, Jolt, OutReason, PlayerOut
from arena.game.inputs import Inputs, Join, PlayerInput
from arena.game.rules import end_now, step, warm_up
from arena.game.settings import Bounds, Difficulty, GameSettings
from arena.game.snapshot import api_game, snapshot, world_snapshot
from arena.game.state import GamePhase, GameState, World, new_game, set_countdown, set_difficulty
from arena.model.types import RobotPose
from arena.tasks import start_task, stop_tasks

if TYPE_CHECKING:
    from arena.store.models import GameResult

_LOGGER = logging.getLogger(__name__)

TAP_S = 0.15  # a `fire` without `held` holds the trigger this long
HOLD_S = 1.0  # a held trigger lets go by itself unless renewed (a browser that vanished)
OVER_HOLD_S = 5.0  # a finished game stays "over" this long before a new Start opens a lobby

JoltSink = Callable[[str, float, float, float], object]  # robot, left, right, duration_s


@dataclass
class _Buttons:
    """What one player holds: the trigger (until `fire_until`) and the ready flag."""

    fire_until: float = 0.0
    ready: bool = False


class GameLoop:
    """One game after another on the bus; commands come as `GameCommand`s on `GAME_COMMANDS`."""

    def __init__(
        self,
        settings: GameSettings,
        bus: Bus,
        seats: Seats,
        robots: Mapping[str, RobotConfig],
        *,
        jolt: JoltSink,
        record: Callable[[GameResult], Awaitable[None]],
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Prepare the loop; `start` runs it."""
        self.settings = settings
        self._world = World.of(settings)
        self._bus = bus
        self._seats = seats
        self._robots = robots
        self._jolt = jolt
        self._record = record
        self._clock = clock
        self.state = self._fresh()
        self._buttons: dict[str, _Buttons] = {}
        self._commands: list[GameCommand] = []
        self._refused: set[str] = set()  # players this game turned away (no retry every tick)
        self._last_tick: float | None = None
        # player -> (t, seen_t) of the tracked pose the game holds
        self._pose_times: dict[str, tuple[float, float | None]] = {}
        self._offered: dict[str, RobotPose] = {}  # this tick's tracked poses, by player
        self._over_at = 0.0
        self._task: asyncio.Task[None] | None = None
        self._writes: set[asyncio.Task[None]] = set()
        self._unsubscribe = bus.subscribe(GAME_COMMANDS, self._commands.append)
        self.ticks = 0
        self.late_ticks = 0
        self.tick_errors = 0

    # ----- lifecycle ---------------------------------------------------------------------------

    async def start(self) -> None:
        """Compile the rules' kernels (in a thread: seconds), publish the first frame, tick."""
        await asyncio.to_thread(warm_up, self._world)
        self._publish_world()
        self._publish(())
        self._task = start_task(self._run(), "game-loop")

    async def stop(self) -> None:
        """Stop ticking, then wait (briefly) for finished games still being written."""
        self._unsubscribe()
        await stop_tasks(self._task)
        self._task = None
        if self._writes:
            await asyncio.wait(self._writes, timeout=10.0)

    async def _run(self) -> None:
        """Tick on absolute deadlines of the loop's clock."""
        loop = asyncio.get_running_loop()
        period = 1.0 / self.settings.tick_hz
        deadline = loop.time()
        while True:
            deadline += period
            delay = deadline - loop.time()
            if delay > 0:
                await asyncio.sleep(delay)
            else:
                self.late_ticks += 1
                deadline += math.floor(-delay / period) * period  # skip, do not queue
                await asyncio.sleep(0)
            try:
                self.tick()
            except Exception:
                self.tick_errors += 1
                _LOGGER.exception("game tick failed")

    # ----- one tick ----------------------------------------------------------------------------

    def tick(self) -> tuple[Event, ...]:
        """Advance the game to now: commands, seats, step, events applied, frame published."""
        now = self._clock()
        dt = 0.0 if self._last_tick is None else max(0.0, now - self._last_tick)
        self._last_tick = now
        self._seats.expire(lobby_open=self.state.phase in (GamePhase.LOBBY, GamePhase.COUNTDOWN))
        start, kicks = self._apply_commands(now)
        over = self.state.phase is GamePhase.OVER
        if over and len(self._seats) and now - self._over_at >= OVER_HOLD_S:
            self._new_game()
        inputs = self._inputs(now, start, kicks)
        self.state, events = step(self.state, inputs, dt)
        self._note_pose_times()
        self.ticks += 1
        for event in events:
            self._apply(event)
        self._publish(events)
        return events

    def _inputs(self, now: float, start: bool, kicks: tuple[str, ...]) -> Inputs:
        """Poses and links from the bus, buttons, presence, and who joins or leaves."""
        state, seats = self.state, self._seats
        poses, links = self._bus.latest(POSES), self._bus.latest(LINK_STATE)
        players: dict[str, PlayerInput] = {}
        leaves: list[str] = []
        self._offered.clear()
        for player in state.players:
            seat = seats.of_player(player.id)
            if seat is None:
                if player.out is None and player.id not in kicks:
                    leaves.append(player.id)
                continue
            tracked, link = poses.get(player.robot), links.get(player.robot)
            if tracked is not None:
                self._offered[player.id] = tracked
            buttons = self._buttons.get(player.id, _Buttons())
            players[player.id] = PlayerInput(
                pose=None if tracked is None else tracked.pose,
                link_up=link is not None and link.connected,
                stale=tracked is None or tracked.stale,
                present=bool(seat.sids),
                fire=now < buttons.fire_until,
                ready=buttons.ready,
            )
        joins: list[Join] = []
        if state.phase in (GamePhase.LOBBY, GamePhase.COUNTDOWN):
            joined = {p.id for p in state.players}
            for seat in seats:
                if seat.player in joined or seat.player in self._refused:
                    continue
                robot = self._robots.get(seat.robot)
                offset = robot.camera_offset_m if robot is not None else None
                joins.append(
                    Join(
                        seat.player,
                        seat.robot,
                        camera_forward_m=offset.forward if offset else 0.0,
                        camera_right_m=offset.right if offset else 0.0,
                        max_wheel_rad_s=robot.max_wheel_speed_rad_s if robot else 20.0,
                    )
                )
        return Inputs(
            players=players, joins=tuple(joins), leaves=tuple(leaves), kicks=kicks, start=start
        )

    def _note_pose_times(self) -> None:
        """Keep the time of each pose the game took this tick (a refused one keeps the old)."""
        held = self.state.poses
        self._pose_times = {pid: self._pose_times[pid] for pid in held if pid in self._pose_times}
        for pid, tracked in self._offered.items():
            if held.get(pid) == tracked.pose:
                self._pose_times[pid] = (tracked.t, tracked.seen_t)

    def _apply_commands(self, now: float) -> tuple[bool, tuple[str, ...]]:
        """Take the commands that came since the last tick; returns (start, kicks)."""
        commands, self._commands[:] = list(self._commands), []
        start, kicks = False, []
        for command in commands:
            try:
                kicked = self._command(command, now)
            except (TypeError, ValueError) as err:  # the senders check; this is the last guard
                _LOGGER.warning("game command %s refused: %s", command.action, err)
                continue
            start = start or command.action is GameAction.START
            kicks += kicked
        return start, tuple(kicks)

    def _command(self, command: GameCommand, now: float) -> list[str]:
        """Apply one command; returns the players it kicks out of a running game."""
        action, player, value = command.action, command.player, command.value
        kicks: list[str] = []
        if action is GameAction.FIRE and player is not None:
            held = {True: now + HOLD_S, False: 0.0, None: now + TAP_S}[value]
            self._buttons.setdefault(player, _Buttons()).fire_until = held
        elif action is GameAction.READY and player is not None:
            self._buttons.setdefault(player, _Buttons()).ready = bool(value)
        elif action is GameAction.STOP:
            if self.state.phase is GamePhase.RUNNING:
                kicks += [p.id for p in self.state.players if p.out is None]
            else:
                self._new_game()
        elif action is GameAction.RESET:
            self._new_game()
        elif action is GameAction.KICK and isinstance(value, str):
            seat = self._seats.of_player(value) or self._seats.of_robot(value)
            if seat is not None:
                kicks.append(seat.player)
                self._seats.release(seat, ReleaseReason.KICKED)
        elif action in (GameAction.COUNTDOWN, GameAction.DIFFICULTY, GameAction.BOUNDS):
            self._set(action, value)
        return kicks

    def _set(self, setting: GameAction, value: Any) -> None:
        """Change one setting of the games to come (and of the lobby, where it can)."""
        if setting is GameAction.COUNTDOWN:
            self.settings = replace(self.settings, countdown_s=value)
            self.state = set_countdown(self.state, value)
        elif setting is GameAction.DIFFICULTY:
            self.settings = replace(self.settings, difficulty=Difficulty(value))
            self.state = set_difficulty(self.state, value)
        else:
            # The camera frame's footprint: a lobby moves to it now, a running game at its end.
            self.settings = replace(self.settings, bounds=Bounds(*value))
            if self.state.phase is not GamePhase.RUNNING:
                self._new_game()

    def _apply(self, event: Event) -> None:
        """The events that act outside the rules: jolts, kicks, game over."""
        if isinstance(event, Jolt):
            self._jolt(event.robot, event.left, event.right, event.duration_s)
        elif isinstance(event, PlayerOut):
            # Why a game ended is in the log: every player's way out (lives, frozen, away, ...).
            _LOGGER.info("player %s on %s is out: %s", event.player, event.robot, event.reason)
            if event.reason is OutReason.KICKED:
                self._buttons.pop(event.player, None)
        elif isinstance(event, GameOver):
            self._game_over(event)

    def end_for_shutdown(self) -> bool:
        """The server stops: a running game ends here and is stored as ended by the shutdown
        (its players may still register it, after a restart too); False if none was running."""
        self._unsubscribe()  # no more commands
        self.state, over = end_now(self.state, "shutdown")
        if over is None:
            return False
        _LOGGER.info("game %s ended by the shutdown (score %d)", over.game_id, over.score)
        self._apply(over)
        self._publish((over,))
        return True

    def _game_over(self, event: GameOver) -> None:
        """Write the game (once, by a task) and release its players' robots."""
        from arena.store.models import session_hash

        seats = [self._seats.of_player(player) for player in event.players]
        sessions = tuple(session_hash(seat.token) for seat in seats if seat is not None)
        result = _result(event, sessions)
        _LOGGER.info(
            "game %s over (%s): score %d, round %d, %d players",
            event.game_id, event.reason, event.score, event.rounds_reached, len(event.players),
        )  # fmt: skip
        self._over_at = self._clock()
        for player, seat in zip(event.players, seats, strict=True):
            self._seats.finish(player, result)
            if seat is not None:
                self._seats.release(seat, ReleaseReason.GAME_OVER)
        self._buttons.clear()
        task = asyncio.get_running_loop().create_task(self._write(result), name="game-record")
        self._writes.add(task)
        task.add_done_callback(self._writes.discard)

    async def _write(self, result: GameResult) -> None:
        """Store the game (the store keeps it in its outbox while the database is down)."""
        try:
            await self._record(result)
        except Exception:
            _LOGGER.exception("game %s could not be recorded", result.id)
            return
        self._bus.publish(GAME_RESULTS, result)

    # ----- games and frames --------------------------------------------------------------------

    def _fresh(self) -> GameState:
        """A new lobby with the current settings."""
        if self._world.settings != self.settings:
            self._world = World.of(self.settings)
        return new_game(self._world, str(uuid.uuid4()), secrets.randbits(32))

    def _new_game(self) -> None:
        """Drop the current game (unstored) and open a fresh lobby; seated players rejoin."""
        self.state = self._fresh()
        self._buttons.clear()
        self._refused.clear()
        self._publish_world()

    def _publish_world(self) -> None:
        """The static world of the current game, for players who join."""
        world = world_snapshot(self.state.world)
        self._bus.publish(GAME_WORLD, {"game_id": self.state.game_id, **world})

    def _publish(self, events: tuple[Event, ...]) -> None:
        """This tick as plain Python types."""
        for event in events:
            if event.type == "join_refused":
                self._refused.add(event.player)  # type: ignore[attr-defined]
        frame = GameFrame(
            tick=self.state.tick,
            snapshot=snapshot(self.state, self._pose_times),
            summary=api_game(self.state),
            events=tuple(e.to_wire() for e in events),
        )
        self._bus.publish(GAME, frame)


def _result(event: GameOver, sessions: tuple[bytes, ...]) -> GameResult:
    """The store's row for a finished game (wall-clock times, ending now); `sessions`: the
    hashes of its players' seat tokens."""
    from arena.store.models import GameResult

    ended = datetime.now(UTC)
    return GameResult(
        id=uuid.UUID(event.game_id),
        started_at=ended - timedelta(seconds=event.duration_s),
        ended_at=ended,
        players=len(event.players),
        rounds_reached=event.rounds_reached,
        score=event.score,
        robots=tuple(event.robots),
        ended_by=event.reason,
        sessions=sessions,
    )
