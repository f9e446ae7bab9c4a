"""The game loop around the rules: seats join, poses and links from the bus, commands, jolts,
game over written once and seats released, late ticks counted on absolute deadlines."""

from __future__ import annotations

import asyncio
import math
import time

from arena.access.seats import Seats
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
)
from arena.game import Bounds, GameSettings
from arena.game.loop import GameLoop
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena.robots.state import LinkState
from tests.game_kit import place


class Clock:
    """A hand-moved monotonic clock."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _link(robot: str, up: bool = True) -> LinkState:
    return LinkState(robot, up, 18081, 0.0, 1.0, 0, 0, None)


def _pose(robot: str, x: float, stale: bool = False) -> RobotPose:
    return RobotPose(robot, 1, Pose2D(x, 1.0, 0.0), 0.0, PoseSource.CAMERA, stale)


def _rig(**changes: object):
    clock = Clock()
    bus = Bus()
    seats = Seats(clock)
    jolts: list[tuple] = []
    written: list = []

    async def record(result) -> None:
        written.append(result)

    settings = GameSettings(
        bounds=Bounds(0.0, 0.0, 3.0, 2.0),
        countdown_s=None,
        **changes,  # type: ignore[arg-type]
    )
    loop = GameLoop(
        settings, bus, seats, {}, jolt=lambda *a: jolts.append(a), record=record, clock=clock
    )
    for robot, x in (("r1", 1.0), ("r2", 2.0)):
        bus.publish(LINK_STATE, _link(robot))
        bus.publish(POSES, _pose(robot, x))
    return clock, bus, seats, loop, jolts, written


def _seat(seats: Seats, robot: str):
    seat = seats.claim([robot], lambda r: True)
    assert seat is not None
    seats.attach(seat, f"sid-{robot}")
    return seat


def _tick(clock: Clock, loop: GameLoop, n: int = 1) -> list:
    events = []
    for _ in range(n):
        clock.t += 1 / 30
        events += loop.tick()
    return events


async def test_seats_join_ready_start_and_kick_releases_the_robot() -> None:
    clock, bus, seats, loop, _, _ = _rig()
    a, b = _seat(seats, "r1"), _seat(seats, "r2")
    _tick(clock, loop)
    assert {p.id for p in loop.state.players} == {a.player, b.player}
    for seat in (a, b):
        bus.publish(GAME_COMMANDS, GameCommand(GameAction.READY, seat.player, True))
    _tick(clock, loop, 2)
    assert bus.latest(GAME)[None].summary["state"] == "running"
    released = []
    seats.on_release(lambda seat, why: released.append((seat.robot, why)))
    bus.publish(GAME_COMMANDS, GameCommand(GameAction.KICK, None, "r2"))
    events = _tick(clock, loop)
    assert released == [("r2", "kicked")]
    assert any(e.type == "player_out" and e.player == b.player for e in events)
    assert seats.of_robot("r2") is None


async def test_link_down_freezes_and_back_resumes() -> None:
    clock, bus, seats, loop, _, _ = _rig()
    a = _seat(seats, "r1")
    _tick(clock, loop)
    bus.publish(GAME_COMMANDS, GameCommand(GameAction.START))
    _tick(clock, loop, 2)
    bus.publish(LINK_STATE, _link("r1", up=False))
    frozen = _tick(clock, loop)
    assert [(e.type, e.reason) for e in frozen if e.type == "player_frozen"] == [
        ("player_frozen", "link_down")
    ]
    bus.publish(LINK_STATE, _link("r1"))
    assert any(e.type == "player_resumed" and e.player == a.player for e in _tick(clock, loop))


async def test_game_over_is_written_once_and_releases_the_seats() -> None:
    clock, bus, seats, loop, _, written = _rig()
    a = _seat(seats, "r1")
    results = []
    bus.subscribe(GAME_RESULTS, results.append)
    _tick(clock, loop)
    bus.publish(GAME_COMMANDS, GameCommand(GameAction.START))
    _tick(clock, loop, 2)
    bus.publish(GAME_COMMANDS, GameCommand(GameAction.STOP))
    events = _tick(clock, loop)
    assert [e.type for e in events].count("game_over") == 1
    _tick(clock, loop, 5)
    await asyncio.sleep(0)
    await asyncio.sleep(0)
    assert len(written) == 1 and results == written
    assert str(written[0].id) == loop.state.game_id
    assert seats.of_robot("r1") is None
    finished = seats.finished(a.token)
    assert finished is not None and finished.result is written[0]
    assert bus.latest(GAME)[None].summary["state"] == "over"
    # A new Start opens a fresh lobby, once the finished game has been shown for a while.
    _seat(seats, "r2")
    _tick(clock, loop)
    assert bus.latest(GAME)[None].summary["state"] == "over"
    clock.t += 5.0
    _tick(clock, loop)
    summary = bus.latest(GAME)[None].summary
    assert summary["state"] == "lobby" and summary["game_id"] != str(written[0].id)


async def test_bad_commands_are_refused_not_fatal() -> None:
    clock, bus, _, loop, _, _ = _rig()
    bus.publish(GAME_COMMANDS, GameCommand(GameAction.DIFFICULTY, None, "impossible"))
    bus.publish(GAME_COMMANDS, GameCommand(GameAction.COUNTDOWN, None, 12.0))
    _tick(clock, loop)
    assert loop.settings.countdown_s == 12.0 and loop.tick_errors == 0


async def test_late_ticks_are_counted_not_queued() -> None:
    _, _, _, loop, _, _ = _rig(tick_hz=50.0)
    loop._clock = time.monotonic
    await loop.start()
    try:
        await asyncio.sleep(0.2)
        time.sleep(0.2)  # noqa: ASYNC251 - the event loop is blocked for ten periods
        before = loop.ticks
        await asyncio.sleep(0.1)
    finally:
        await loop.stop()
    assert loop.late_ticks >= 1
    # No burst of ten catch-up ticks: about five periods' worth of ticks in 0.1 s.
    assert loop.ticks - before <= 7


async def test_a_hit_becomes_a_jolt_on_the_robot() -> None:
    clock, bus, seats, loop, jolts, _ = _rig()
    _seat(seats, "r1")
    _tick(clock, loop)
    bus.publish(GAME_COMMANDS, GameCommand(GameAction.START))
    _tick(clock, loop, 2)
    loop.state = place(loop.state, (1.05, 1.0))  # touching r1 at (1.0, 1.0)
    events = _tick(clock, loop, 3)
    hit = next(e for e in events if e.type == "jolt")
    assert jolts == [("r1", hit.left, hit.right, hit.duration_s)]
    assert hit.left < 0 and hit.right < 0  # backing away from a zombie ahead


async def test_each_players_snapshot_pose_carries_the_time_of_the_tracked_pose() -> None:
    clock, bus, seats, loop, _, _ = _rig()
    a = _seat(seats, "r1")
    _tick(clock, loop, 2)  # joined, then observed

    def row() -> dict:
        players = bus.latest(GAME)[None].snapshot["players"]
        return next(p for p in players if p["id"] == a.player)

    assert row()["pose"] == [1.0, 1.0, 0.0] and (row()["pose_t"], row()["seen_t"]) == (0.0, None)
    pose = Pose2D(1.5, 1.0, 0.0)
    bus.publish(POSES, RobotPose("r1", 1, pose, 99.9876543, PoseSource.FUSED, seen_t=99.95))
    _tick(clock, loop)
    assert row()["pose"] == [1.5, 1.0, 0.0] and row()["pose_t"] == 99.987654
    assert row()["seen_t"] == 99.95
    nan = RobotPose("r1", 1, Pose2D(math.nan, 1.0, 0.0), 100.5, PoseSource.FUSED)
    bus.publish(POSES, nan)  # not usable: the game keeps the last pose, and its time
    _tick(clock, loop, 2)
    assert row()["pose"] == [1.5, 1.0, 0.0] and row()["pose_t"] == 99.987654


async def test_the_camera_footprint_becomes_the_lobbys_bounds() -> None:
    """A footprint from the camera frame's lock (through the game context's follower) moves the
    lobby's world to it; the same footprint again changes nothing."""
    from arena.app.game import _follow_footprint
    from arena.bus import CAMERA_STATS
    from arena.vision.pipeline import CameraStats
    from arena.vision.sources import SourceStatus
    from arena.vision.status import CameraStatus

    clock, bus, _, loop, _, _ = _rig()
    worlds: list[dict] = []
    bus.subscribe(GAME_WORLD, worlds.append)
    unsubscribe = _follow_footprint(bus)

    def stats(footprint):
        return CameraStats(
            "top", CameraStatus.OK, "", SourceStatus.STREAMING, 30.0, 1, 1, 1, 1, 10, 0, 3, True,
            0, 0, frame="camera", footprint_m=footprint,
        )  # fmt: skip

    bus.publish(CAMERA_STATS, stats(None))
    _tick(clock, loop)
    assert loop.settings.bounds == Bounds(0.0, 0.0, 3.0, 2.0) and not worlds
    bus.publish(CAMERA_STATS, stats((-1.3, -0.6, 1.35, 0.9)))
    bus.publish(CAMERA_STATS, stats((-1.3, -0.6, 1.35, 0.9)))
    _tick(clock, loop)
    assert loop.settings.bounds == Bounds(-1.3, -0.6, 1.35, 0.9)
    assert loop.state.world.settings.bounds == Bounds(-1.3, -0.6, 1.35, 0.9)
    assert len(worlds) == 1
    unsubscribe()
    bus.publish(CAMERA_STATS, stats((0.0, 0.0, 1.0, 1.0)))
    _tick(clock, loop)
    assert loop.settings.bounds == Bounds(-1.3, -0.6, 1.35, 0.9)
