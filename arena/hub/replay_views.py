"""`arena replay`'s `/game` and `/kiosk`: a recorded game as its players and the kiosk saw it.

`/game` here is read-only and needs no seat: a browser connects with `auth {robot}` (the replay's
`/play?robot=NAME`) and gets what that robot's player got live, as the replayer publishes it on the
bus: `welcome` (the world, the robot's camera intrinsics, the game now), `snapshot`, `events`,
`pose` (its own robot), `world`, `camera_info`, `game_over` (as its player was told the game ended,
without the live server's link to the register page: a replay registers nobody) and the robot's
recorded video as `frame` (header, JPEG bytes), one frame in flight per viewer (the next waits for
its ack, newest first). Anything a viewer sends is refused. `/kiosk` sends the recorded boards on connect and as the replay reaches
new ones.
"""

from __future__ import annotations

import asyncio
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import socketio

from arena.bus import GAME, GAME_WORLD, KIOSK_SCORES, POSES, ROBOT_FRAMES, Bus, Unsubscribe
from arena.hub import acks
from arena.hub.emitter import Emitter
from arena.hub.engineio_compat import backlog, emit_acked
from arena.hub.game_push import MAX_BEHIND, pose_message
from arena.hub.kiosk import ListenOnlyNamespace
from arena.hub.relay import CAMERA_EVENT, FRAME_EVENT, VIDEO_EVENT
from arena.model.types import JpegFrame, RobotPose
from arena.recording.replayer import CAMERA_INFO
from arena.vision.mjpeg import jpeg_size

GAME_NS, KIOSK_NS = "/game", "/kiosk"
VIEWERS_ROOM = "viewers"
ACK_TIMEOUT_S = 1.0
MAX_NAME = 64


def _room(robot: str) -> str:
    return f"robot:{robot}"


@dataclass(eq=False)
class _Viewer:
    sid: str
    robot: str
    in_flight: bool = False
    pending: JpegFrame | None = None
    timer: asyncio.TimerHandle | None = None


class ReplayGame(ListenOnlyNamespace):
    """`/game` for watching one robot of a recording."""

    refusal = acks.refused("this is a replay: nothing here drives a robot")

    def __init__(self, bus: Bus, emitter: Emitter, robots: Mapping[str, bool]) -> None:
        """`robots`: the recording's robots, True for those with recorded video."""
        super().__init__(GAME_NS)
        self._bus = bus
        self._emitter = emitter
        self._robots = dict(robots)
        self._viewers: dict[str, _Viewer] = {}
        self._snapshot: Mapping[str, Any] | None = None
        self._summary: Mapping[str, Any] | None = None
        self._events: list[Mapping[str, Any]] = []
        self._poses: dict[str, RobotPose] = {}
        self._worlds: list[Mapping[str, Any]] = []
        self._infos: dict[str, Mapping[str, Any]] = {}
        self._pending_snapshot = False
        self.frames_sent = 0
        self._unsubscribes: list[Unsubscribe] = [
            bus.subscribe(GAME, self._on_game),
            bus.subscribe(GAME_WORLD, self._on_world),
            bus.subscribe(POSES, self._on_pose),
            bus.subscribe(CAMERA_INFO, self._on_info),
            bus.subscribe(ROBOT_FRAMES, self._on_frame),
        ]

    # ----- bus callbacks ------------------------------------------------------------------------

    def _on_game(self, frame: Any) -> None:
        if frame.snapshot:
            self._snapshot, self._summary = frame.snapshot, frame.summary
            self._pending_snapshot = True
        self._events += frame.events
        self._emitter.wake()

    def _on_world(self, world: Mapping[str, Any]) -> None:
        self._worlds.append(world)
        self._emitter.wake()

    def _on_pose(self, pose: RobotPose) -> None:
        if not pose.stale and any(v.robot == pose.robot for v in self._viewers.values()):
            self._poses[pose.robot] = pose
            self._emitter.wake()

    def _on_info(self, info: Mapping[str, Any]) -> None:
        robot = info["robot"]
        self._infos[robot] = info
        for viewer in self._viewers.values():
            if viewer.robot == robot:
                self._emitter.spawn(self._send_info(viewer.sid, info), "replay camera_info")

    def _on_frame(self, frame: JpegFrame) -> None:
        for viewer in list(self._viewers.values()):
            if viewer.robot != frame.source:
                continue
            if viewer.in_flight:
                viewer.pending = frame  # the newest waits for the ack; older ones are gone
            else:
                self._emitter.spawn(self._send_frame(viewer, frame), "replay frame")

    # ----- the namespace ------------------------------------------------------------------------

    async def on_connect(self, sid: str, environ: dict, auth: Any = None) -> None:
        """A viewer of `auth.robot` (any robot of the recording)."""
        robot = auth.get("robot") if isinstance(auth, dict) else None
        if not isinstance(robot, str) or not self._known(robot):
            names = ", ".join(sorted(self._robots)) or "none"
            raise socketio.exceptions.ConnectionRefusedError(f"say which robot to watch ({names})")
        self._viewers[sid] = _Viewer(sid, robot)
        await self.enter_room(sid, VIEWERS_ROOM)
        await self.enter_room(sid, _room(robot))
        player = None
        for row in (self._snapshot or {}).get("players", ()):
            if isinstance(row, dict) and row.get("robot") == robot:
                player = row.get("id")
        world = self._bus.latest(GAME_WORLD).get(None)
        welcome = {
            "player": player,
            "robot": robot,
            "world": None if world is None else dict(world),
            "camera": dict(self._infos[robot]) if robot in self._infos else None,
            "cameras": {},
            "snapshot": None if self._snapshot is None else dict(self._snapshot),
            "summary": None if self._summary is None else dict(self._summary),
            "replay": True,
        }
        await self._emitter.emit("welcome", welcome, GAME_NS, sid)
        recorded = self._robots.get(robot, False)
        video = "streaming" if recorded else "no camera"
        reason = "" if recorded else "no video of this robot was recorded"
        status = {"robot": robot, "status": video, "reason": reason, "hint": reason}
        await self._emitter.emit(VIDEO_EVENT, status, GAME_NS, sid)

    def _known(self, robot: str) -> bool:
        """A robot of the recording: with video, or with poses replayed so far."""
        return len(robot) <= MAX_NAME and (
            robot in self._robots or robot in self._bus.latest(POSES)
        )

    async def on_disconnect(self, sid: str, *reason: Any) -> None:
        viewer = self._viewers.pop(sid, None)
        if viewer is not None and viewer.timer is not None:
            viewer.timer.cancel()

    def close(self) -> None:
        """Stop listening to the bus."""
        for unsubscribe in self._unsubscribes:
            unsubscribe()
        self._unsubscribes.clear()

    # ----- sending (the emitter's sender) -------------------------------------------------------

    async def flush(self) -> None:
        """Own poses, worlds, the newest snapshot and the events since the last flush."""
        poses, self._poses = self._poses, {}
        for robot, pose in poses.items():
            await self._emitter.emit("pose", pose_message(pose), GAME_NS, _room(robot))
        worlds, self._worlds = self._worlds, []
        for world in worlds:
            await self._emitter.emit("world", dict(world), GAME_NS, VIEWERS_ROOM)
        if self._pending_snapshot and self._snapshot is not None:
            self._pending_snapshot = False
            # A viewer still reading earlier ones skips this one (the next replaces it anyway).
            sio = self._emitter.sio
            behind = [
                sid
                for sid, _ in sio.manager.get_participants(GAME_NS, VIEWERS_ROOM)
                if backlog(sio, sid, GAME_NS) > MAX_BEHIND
            ]
            await self._emitter.emit(
                "snapshot", dict(self._snapshot), GAME_NS, VIEWERS_ROOM, behind
            )
        events, self._events = self._events, []
        if events:
            await self._emitter.emit("events", [dict(e) for e in events], GAME_NS, VIEWERS_ROOM)
        for event in events:
            if event.get("type") == "game_over":
                await self._send_game_over(event)

    async def _send_game_over(self, event: Mapping[str, Any]) -> None:
        """The end of the game to the viewers of its robots (every viewer if it names none)."""
        robots = event.get("robots")
        rooms = (
            [_room(r) for r in robots if isinstance(r, str)]
            if isinstance(robots, list | tuple) and robots
            else [VIEWERS_ROOM]
        )
        for room in rooms:
            await self._emitter.emit("game_over", dict(event), GAME_NS, room)

    async def _send_info(self, sid: str, info: Mapping[str, Any]) -> None:
        await self._emitter.emit(CAMERA_EVENT, dict(info), GAME_NS, sid)

    async def _send_frame(self, viewer: _Viewer, frame: JpegFrame) -> None:
        size = jpeg_size(frame.data)
        if size is None or self._viewers.get(viewer.sid) is not viewer:
            return
        p = frame.pose
        header = {
            "robot": frame.source,
            "seq": self.frames_sent + 1,
            "t": frame.t,
            "pose": None if p is None else {"x": p.x, "y": p.y, "yaw": p.yaw},
            "width": size[0],
            "height": size[1],
            "age_s": 0.0,
        }
        viewer.in_flight = True

        async def acked(*_: Any) -> None:
            self._free(viewer)

        if not await emit_acked(
            self._emitter.sio, FRAME_EVENT, (header, frame.data), viewer.sid, GAME_NS, acked
        ):
            viewer.in_flight = False
            return
        self.frames_sent += 1
        viewer.timer = asyncio.get_running_loop().call_later(ACK_TIMEOUT_S, self._free, viewer)

    def _free(self, viewer: _Viewer) -> None:
        """The viewer acknowledged (or the ack is overdue): it gets the newest frame, if any."""
        if viewer.timer is not None:
            viewer.timer.cancel()
            viewer.timer = None
        viewer.in_flight = False
        frame, viewer.pending = viewer.pending, None
        if frame is not None and self._viewers.get(viewer.sid) is viewer:
            self._emitter.spawn(self._send_frame(viewer, frame), "replay frame")


class ReplayKiosk(ListenOnlyNamespace):
    """`/kiosk`: the boards as recorded at the replay's position."""

    refusal = acks.refused("the kiosk only listens")

    def __init__(self, bus: Bus, emitter: Emitter) -> None:
        super().__init__(KIOSK_NS)
        self._bus = bus
        self._emitter = emitter
        self._pending: Mapping[str, Any] | None = None
        self._unsubscribe = bus.subscribe(KIOSK_SCORES, self._on_scores)

    def _on_scores(self, scores: Mapping[str, Any]) -> None:
        self._pending = scores
        self._emitter.wake()

    def _now(self) -> dict[str, Any]:
        scores = self._bus.latest(KIOSK_SCORES).get(None)
        return {"error": "no boards in this recording yet"} if scores is None else dict(scores)

    async def on_connect(self, sid: str, environ: dict, auth: Any = None) -> None:
        await self._emitter.emit("scores", self._now(), KIOSK_NS, sid)

    async def flush(self) -> None:
        """New boards to every kiosk."""
        scores, self._pending = self._pending, None
        if scores is not None:
            await self._emitter.emit("scores", dict(scores), KIOSK_NS)

    def close(self) -> None:
        """Stop listening to the bus."""
        self._unsubscribe()
