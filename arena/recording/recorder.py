"""Bus topics -> the recording writer: poses, drive commands, the game, the kiosk's boards and
(with `camera_fps`) the cameras' JPEG frames, stamped on arrival."""

from __future__ import annotations

import base64
import time
from collections.abc import Callable, Mapping
from typing import Any

from arena.bus import (
    CAMERA_FRAMES,
    DRIVE_COMMANDS,
    GAME,
    GAME_WORLD,
    KIOSK_SCORES,
    POSES,
    ROBOT_FRAMES,
    Bus,
    GameFrame,
    Unsubscribe,
)
from arena.model.jsonable import to_jsonable
from arena.model.rate import TokenBucket
from arena.model.types import DriveCommand, JpegFrame, RobotPose
from arena.recording import schemas
from arena.recording.writer import RecordingWriter


def pose_message(pose: RobotPose) -> dict[str, Any]:
    """A `/poses` message (its fields as the `arena.RobotPose` schema says)."""
    return {
        "robot": pose.robot,
        "marker_id": pose.marker_id,
        "pose": {"x": pose.pose.x, "y": pose.pose.y, "yaw": pose.pose.yaw},
        "source": pose.source.value,
        "t": pose.t,
        "seen_t": pose.seen_t,
        "stale": pose.stale,
    }


def drive_message(command: DriveCommand) -> dict[str, Any]:
    """A `/drive` message."""
    return {
        "robot": command.robot,
        "left": command.left,
        "right": command.right,
        "ttl_s": command.ttl_s,
        "t": command.t,
    }


def _game_message(item: tuple[GameFrame, bool]) -> dict[str, Any]:
    frame, with_snapshot = item
    return {
        "tick": frame.tick,
        "events": to_jsonable(list(frame.events)),
        "summary": to_jsonable(frame.summary),
        "snapshot": to_jsonable(frame.snapshot) if with_snapshot else None,
    }


def image_message(item: tuple[JpegFrame, int, bool]) -> dict[str, Any]:
    """A `foxglove.CompressedImage` message (JSON: the JPEG in base64), stamped with the capture
    time on the wall clock; a robot's also with its stamped `pose` and `t`."""
    frame, captured_ns, robot = item
    message: dict[str, Any] = {
        "timestamp": {"sec": captured_ns // 1_000_000_000, "nsec": captured_ns % 1_000_000_000},
        "frame_id": frame.source,
        "format": "jpeg",
        "data": base64.b64encode(frame.data).decode("ascii"),
        "t": frame.t,
    }
    if robot:
        p = frame.pose
        message["pose"] = None if p is None else {"x": p.x, "y": p.y, "yaw": p.yaw}
    return message


def _plain(value: Mapping[str, Any]) -> Any:
    return to_jsonable(dict(value))


class Recorder:
    """Feeds one writer from the bus; a game tick is recorded when it has events or a snapshot
    is due (every `snapshot_interval_s`), so an idle lobby costs a message a second or so. With
    `camera_fps` > 0, each camera's frames are recorded at most that often (a token bucket per
    camera), the JPEG bytes as received."""

    def __init__(
        self,
        bus: Bus,
        writer: RecordingWriter,
        snapshot_interval_s: float,
        wall_clock_ns: Callable[[], int] = time.time_ns,
        camera_fps: float = 0.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._bus = bus
        self._writer = writer
        self._snapshot_interval_ns = int(snapshot_interval_s * 1e9)
        self._clock = wall_clock_ns
        self._monotonic = clock
        self._next_snapshot_ns = 0
        self._camera_fps = camera_fps
        self._budgets: dict[tuple[str, str], TokenBucket] = {}
        self.frames_skipped = 0  # frames over `camera_fps` (not recorded by design)

    def start(self) -> Unsubscribe:
        """Subscribe to the bus; returns the function that stops recording from it."""
        unsubscribes = [
            self._bus.subscribe(POSES, self._on_pose),
            self._bus.subscribe(DRIVE_COMMANDS, self._on_drive),
            self._bus.subscribe(GAME, self._on_game),
            self._bus.subscribe(GAME_WORLD, self.on_world),
            self._bus.subscribe(KIOSK_SCORES, self.on_scores),
        ]
        if self._camera_fps > 0:
            unsubscribes += [
                self._bus.subscribe(CAMERA_FRAMES, self._on_camera_frame),
                self._bus.subscribe(ROBOT_FRAMES, self._on_robot_frame),
            ]
        # What is known already (a world sent before recording started) is the state to begin with.
        for world in self._bus.latest(GAME_WORLD).values():
            self.on_world(world)

        def unsubscribe() -> None:
            for stop in unsubscribes:
                stop()

        return unsubscribe

    def _on_pose(self, pose: RobotPose) -> None:
        self._writer.put(schemas.POSES, self._clock(), pose_message, pose)

    def _on_drive(self, command: DriveCommand) -> None:
        self._writer.put(schemas.DRIVE, self._clock(), drive_message, command)

    def _on_game(self, frame: GameFrame) -> None:
        now = self._clock()
        snapshot_due = now >= self._next_snapshot_ns
        if not frame.events and not snapshot_due:
            return
        if snapshot_due:
            self._next_snapshot_ns = now + self._snapshot_interval_ns
        self._writer.put(schemas.GAME, now, _game_message, (frame, snapshot_due))

    def on_world(self, world: Mapping[str, Any]) -> None:
        """A game's world (latched: each new file begins with it)."""
        self._writer.put(schemas.GAME_WORLD, self._clock(), _plain, world, latch="world")

    def on_scores(self, scores: Mapping[str, Any]) -> None:
        """The kiosk's boards as sent (latched)."""
        self._writer.put(schemas.KIOSK, self._clock(), _plain, scores, latch="scores")

    def _on_camera_frame(self, frame: JpegFrame) -> None:
        self._frame(schemas.camera_channel(frame.source), "camera", frame)

    def _on_robot_frame(self, frame: JpegFrame) -> None:
        now = self._clock()
        if frame.camera_info is not None:
            channel = schemas.robot_camera_info_channel(frame.source)
            self._writer.put(channel, now, _plain, frame.camera_info, latch=frame.source)
        self._frame(schemas.robot_camera_channel(frame.source), "robot", frame)

    def _frame(self, channel: schemas.Channel, kind: str, frame: JpegFrame) -> None:
        mono = self._monotonic()
        budget = self._budgets.get((kind, frame.source))
        if budget is None:
            budget = self._budgets[(kind, frame.source)] = TokenBucket(self._camera_fps, 1, mono)
        if budget.take(mono) > 0:
            self.frames_skipped += 1
            return
        now = self._clock()
        captured_ns = now - max(0, int((mono - frame.t) * 1e9))
        self._writer.put(
            channel, now, image_message, (frame, captured_ns, kind == "robot"), size=len(frame.data)
        )
