"""The game's pushes to `/game`, `/operator` and `/kiosk` (a sender of arena.hub.emitter).

Game frames come from the bus at the tick rate; each flush sends the newest snapshot and every
event since the last one (a frame that arrives while a flush is under way is coalesced, events
never are). A seated player's own robot pose goes to their browser as soon as it is tracked
(`pose`), not a tick later in the snapshot. Finished games make `/kiosk` boards (read from the store in a task of the emitter's,
so the database never holds back a push); seat releases tell the player's browser why.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from arena.access.seats import ReleaseReason, Seat, Seats
from arena.bus import (
    BOARDS_CHANGED,
    CAMERA_STATS,
    GAME,
    GAME_RESULTS,
    GAME_WORLD,
    KIOSK_SCORES,
    LINK_STATE,
    POSES,
    Bus,
    GameFrame,
    Unsubscribe,
)
from arena.hub.emitter import Emitter
from arena.hub.engineio_compat import backlog
from arena.model.jsonable import to_jsonable, tracked_pose_fields
from arena.model.types import RobotPose

if TYPE_CHECKING:  # the pipeline module pulls in OpenCV
    from arena.vision.pipeline import CameraStats

_LOGGER = logging.getLogger(__name__)

GAME_NS, OPERATOR_NS, KIOSK_NS = "/game", "/operator", "/kiosk"
PLAYERS_ROOM = "players"
MAX_PLAYERS = 10
TOP = 10
MAX_BEHIND = 8  # a client with more packets than this still queued misses snapshots until it reads


def seat_row(seat: Seat) -> dict[str, Any]:
    """A seat as the operator sees it: who (the client address), since when (Unix seconds),
    ready or not."""
    return {
        "player": seat.player,
        "robot": seat.robot,
        "connected": bool(seat.sids),
        "address": seat.address,
        "since": round(seat.since),
        "ready": seat.ready,
    }


def pose_message(pose: RobotPose) -> dict[str, Any]:
    """`/game`'s `pose`: the robot's tracked pose (as a snapshot's player row has it), the time it is
    for, and the capture time of the newest camera frame in it."""
    return {
        "robot": pose.robot,
        **tracked_pose_fields(pose.pose, pose.t, pose.seen_t),
        "source": pose.source.value,
    }


class GamePush:
    """Bus -> Socket.IO for the game namespaces."""

    def __init__(
        self,
        bus: Bus,
        emitter: Emitter,
        seats: Seats,
        robots: Sequence[str],
        camera_of: Callable[[str], dict[str, Any]],
        store: Any,
    ) -> None:
        """`camera_of(robot)`: its camera's intrinsics and mount (arena.hub.camera_info);
        `store`: arena.store. It listens from now on; `emitter.add(push)` sends."""
        self._bus = bus
        self._emitter = emitter
        self._emit = emitter.emit
        self._sio = emitter.sio
        self._seats = seats
        self._robots = tuple(robots)
        self._camera_of = camera_of
        self._store = store
        self._frame: GameFrame | None = None
        self._events: list[Mapping[str, Any]] = []
        self._worlds: list[Mapping[str, Any]] = []
        self._results = 0
        self._releases: list[tuple[list[str], str]] = []
        self._camera_status: dict[str, str] = {}
        self._cameras_changed: list[dict[str, Any]] = []
        self._links: dict[str, Any] = {}  # robot -> its newest link state, not yet sent
        self._poses: dict[str, RobotPose] = {}  # seated robot -> its newest pose, not yet sent
        self._pose_sent: dict[str, float] = {}  # robot -> the time of the newest pose sent
        self._wake = emitter.wake
        self.sent = 0
        self.skipped = 0  # snapshots not sent to a client that was behind
        self._unsubscribes: list[Unsubscribe] = [
            bus.subscribe(GAME, self._on_frame),
            bus.subscribe(GAME_WORLD, self._on_world),
            bus.subscribe(GAME_RESULTS, self._on_result),
            bus.subscribe(BOARDS_CHANGED, self._on_result),
            bus.subscribe(CAMERA_STATS, self._on_camera),
            bus.subscribe(LINK_STATE, self._on_link),
            bus.subscribe(POSES, self._on_pose),
            seats.on_release(self._on_release),
        ]

    def close(self) -> None:
        """Stop listening."""
        for unsubscribe in self._unsubscribes:
            unsubscribe()
        self._unsubscribes.clear()

    # ----- bus callbacks (synchronous: queue and wake) -----------------------------------------

    def _on_frame(self, frame: GameFrame) -> None:
        """The newest tick replaces the pending one; its events are added to the pending ones."""
        self._frame = frame
        self._events += frame.events
        self._wake()

    def _on_world(self, world: Mapping[str, Any]) -> None:
        """A new game: its static world goes to players and the console."""
        self._worlds.append(world)
        self._wake()

    def _on_result(self, result: Any) -> None:
        """A game was stored (or registered), or the operator changed the boards: the kiosk gets
        new boards."""
        self._results += 1
        self._wake()

    def _on_release(self, seat: Seat, reason: ReleaseReason) -> None:
        """A seat was released: tell its browser why."""
        self._releases.append((list(seat.sids), reason))
        self._wake()

    def _on_link(self, state: Any) -> None:
        """A robot's link changed (or beat): the console gets the newest, with the next tick."""
        self._links[state.robot] = state

    def _on_pose(self, pose: RobotPose) -> None:
        """A tracked pose of a seated robot goes to its player at once (not one as old as a pose
        sent before; a stale one waits for the snapshot, which says so)."""
        if pose.stale or pose.t <= self._pose_sent.get(pose.robot, -math.inf):
            return
        seat = self._seats.of_robot(pose.robot)
        if seat is not None and seat.sids:
            self._poses[pose.robot] = pose
            self._wake()

    def _on_camera(self, stats: CameraStats) -> None:
        """Pass on a change of a camera's status (not every stats report)."""
        status = stats.status.value
        if self._camera_status.get(stats.camera) != status:
            self._camera_status[stats.camera] = status
            change = {"camera": stats.camera, "status": status, "detail": stats.detail}
            self._cameras_changed.append(change)
            self._wake()

    # ----- what a new connection gets ----------------------------------------------------------

    def _game_now(self) -> dict[str, Any]:
        """The current frame's snapshot and summary (empty before the first tick)."""
        frame = self._bus.latest(GAME).get(None)
        return {
            "snapshot": None if frame is None else dict(frame.snapshot),
            "summary": None if frame is None else dict(frame.summary),
        }

    async def welcome(self, sid: str, seat: Seat) -> None:
        """A player's `/game` connection: who they are, the world, their camera, the game now."""
        world = self._bus.latest(GAME_WORLD).get(None)
        await self._emit(
            "welcome",
            {
                "player": seat.player,
                "robot": seat.robot,
                "world": None if world is None else dict(world),
                "camera": self._camera_of(seat.robot),
                "cameras": dict(self._camera_status),
                **self._game_now(),
            },
            GAME_NS,
            sid,
        )

    def operator_snapshot(self) -> dict[str, Any]:
        """Everything, for an operator console that just connected."""
        world = self._bus.latest(GAME_WORLD).get(None)
        return {
            **self._game_now(),
            "world": None if world is None else dict(world),
            "seats": [seat_row(s) for s in self._seats],
            "links": [to_jsonable(v) for v in self._bus.latest(LINK_STATE).values()],
            "poses": [to_jsonable(v) for v in self._bus.latest(POSES).values()],
            "cameras": [to_jsonable(v) for v in self._bus.latest(CAMERA_STATS).values()],
            "robot_cameras": {robot: self._camera_of(robot) for robot in self._robots},
        }

    async def boards(self) -> dict[str, Any]:
        """The kiosk's boards: top scores per player count (all time and today), statistics."""
        try:
            stats = await self._store.statistics()
            boards = {}
            for players in range(1, MAX_PLAYERS + 1):
                top = await self._store.top_scores(players, TOP)
                today = await self._store.top_scores(players, TOP, today=True)
                if top or today:
                    boards[str(players)] = {
                        "all": [to_jsonable(r) for r in top],
                        "today": [to_jsonable(r) for r in today],
                    }
            league = await self._league_boards() if self._store.arena else None
        except OSError as err:  # StoreUnavailable
            return {"error": f"scores unavailable: {err}"}
        answer: dict[str, Any] = {"boards": boards, "statistics": to_jsonable(stats)}
        if league is not None:
            answer["arena"] = self._store.arena
            answer["league"] = league
        return answer

    async def _league_boards(self) -> dict[str, Any]:
        """Every arena's best of all time per player count, with the league's statistics."""
        boards = {}
        for players in range(1, MAX_PLAYERS + 1):
            top = await self._store.top_scores(players, TOP, league=True)
            if top:
                boards[str(players)] = [to_jsonable(r) for r in top]
        stats = await self._store.statistics(league=True)
        return {"boards": boards, "statistics": to_jsonable(stats)}

    # ----- the flush ---------------------------------------------------------------------------

    async def flush(self) -> None:
        """Send what is pending: own poses, worlds, the newest frame, events, news, boards."""
        await self._send_poses()
        worlds, self._worlds = self._worlds, []
        for world in worlds:
            await self._emit("world", dict(world), GAME_NS, PLAYERS_ROOM)
            await self._emit("world", dict(world), OPERATOR_NS)
        frame, self._frame = self._frame, None
        if frame is not None:
            await self._send_frame(frame)
        events, self._events = self._events, []
        if events:
            await self._send_events([dict(e) for e in events])
        await self._send_news()
        if self._results:
            self._results = 0
            self._emitter.spawn(self._send_boards(), "kiosk-boards")
        self.sent += 1

    async def _send_boards(self) -> None:
        """The kiosk's new boards (the store's queries take a while)."""
        boards = await self.boards()
        await self._emit("scores", boards, KIOSK_NS)
        self._bus.publish(KIOSK_SCORES, boards)

    async def publish_boards(self) -> None:
        """The boards as they are now, on the bus only (where the recording starts from)."""
        self._bus.publish(KIOSK_SCORES, await self.boards())

    def behind(self, namespace: str, room: str | None = None) -> list[str]:
        """Clients of `namespace` (in `room`) whose queue holds more than MAX_BEHIND packets."""
        participants = self._sio.manager.get_participants(namespace, room)
        return [sid for sid, _ in participants if backlog(self._sio, sid, namespace) > MAX_BEHIND]

    async def _send_frame(self, frame: GameFrame) -> None:
        """The tick's snapshot to the players, with the summary and seats to the console.

        A slow client skips snapshots (the next one replaces them anyway) until it has read what
        is queued for it; events are never skipped.
        """
        lagging = self.behind(GAME_NS, PLAYERS_ROOM)
        self.skipped += len(lagging)
        await self._emit("snapshot", dict(frame.snapshot), GAME_NS, PLAYERS_ROOM, lagging)
        console = {
            "snapshot": dict(frame.snapshot),
            "summary": dict(frame.summary),
            "seats": [seat_row(s) for s in self._seats],
        }
        await self._emit("game", console, OPERATOR_NS, skip=self.behind(OPERATOR_NS))

    async def _send_poses(self) -> None:
        """Each seated player's newest own pose, to their browser (unless it is behind)."""
        poses, self._poses = self._poses, {}
        for robot, pose in poses.items():
            self._pose_sent[robot] = pose.t
            seat = self._seats.of_robot(robot)
            for sid in () if seat is None else list(seat.sids):
                if backlog(self._sio, sid, GAME_NS) <= MAX_BEHIND:
                    await self._emit("pose", pose_message(pose), GAME_NS, sid)

    async def _send_events(self, events: list[dict[str, Any]]) -> None:
        """Every event since the last send; a game over also as its own message."""
        await self._emit("events", events, GAME_NS, PLAYERS_ROOM)
        await self._emit("events", events, OPERATOR_NS)
        for event in events:
            if event["type"] == "game_over":
                over = {**event, "register": "/register"}
                await self._emit("game_over", over, GAME_NS, PLAYERS_ROOM)

    async def _send_news(self) -> None:
        """Released seats (a kicked browser is then disconnected), link and camera changes."""
        emit = self._emit
        releases, self._releases = self._releases, []
        for sids, reason in releases:
            for sid in sids:
                await emit("released", {"reason": reason}, GAME_NS, sid)
                if reason == "kicked":
                    await self._sio.disconnect(sid, namespace=GAME_NS)
        links, self._links = self._links, {}
        if links:
            await emit("links", [to_jsonable(v) for v in links.values()], OPERATOR_NS)
        changed, self._cameras_changed = self._cameras_changed, []
        for camera in changed:
            await emit("camera", camera, GAME_NS, PLAYERS_ROOM)
            await emit("camera", camera, OPERATOR_NS)
