"""Bus topics -> the recording writer: poses, drive commands and the game, stamped on arrival."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from arena.bus import DRIVE_COMMANDS, GAME, POSES, Bus, GameFrame, Unsubscribe
from arena.model.jsonable import to_jsonable
from arena.model.types import DriveCommand, RobotPose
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


class Recorder:
    """Feeds one writer from the bus; a game tick is recorded when it has events or a snapshot
    is due (every `snapshot_interval_s`), so an idle lobby costs a message a second or so."""

    def __init__(
        self,
        bus: Bus,
        writer: RecordingWriter,
        snapshot_interval_s: float,
        wall_clock_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        self._bus = bus
        self._writer = writer
        self._snapshot_interval_ns = int(snapshot_interval_s * 1e9)
        self._clock = wall_clock_ns
        self._next_snapshot_ns = 0

    def start(self) -> Unsubscribe:
        """Subscribe to the bus; returns the function that stops recording from it."""
        unsubscribes = [
            self._bus.subscribe(POSES, self._on_pose),
            self._bus.subscribe(DRIVE_COMMANDS, self._on_drive),
            self._bus.subscribe(GAME, self._on_game),
        ]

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
