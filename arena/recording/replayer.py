"""A recording played back onto the bus at its own spacing in time, as if it were live.

The file is read in a worker thread a batch at a time (never on the loop), where each message is
checked and decoded (a camera frame's base64 too); the loop waits until the playback clock reaches
each message and publishes it: poses, game ticks, the game's world, the kiosk's boards, the robots'
camera frames and intrinsics. A seek starts a new pass from the new position; pausing holds the
clock and the pass with it. A pass begins with the state at its position: the newest world, boards
and intrinsics before it (read once, at the start), and the newest game snapshot of the `LEAD_S`
before it, published at once without its events.
"""

from __future__ import annotations

import asyncio
import base64
import binascii
import logging
from collections.abc import Iterable, Iterator, Mapping
from itertools import islice
from pathlib import Path
from typing import Any

from arena.bus import GAME, GAME_WORLD, KIOSK_SCORES, POSES, ROBOT_FRAMES, Bus, GameFrame, Topic
from arena.model.numbers import NumberError, finite_number
from arena.model.types import JpegFrame, Pose2D, PoseSource, RobotPose
from arena.recording import schemas
from arena.recording.playback import PlaybackClock
from arena.recording.reader import RecordedMessage, iter_recording

_LOGGER = logging.getLogger(__name__)

BATCH = 512
MAX_NAME = 64
LEAD_S = 2.0  # a seek looks this far back for the game's snapshot at its position
MAX_JPEG_BYTES = 4 * 2**20
SOURCES = {s.value: s for s in PoseSource}
# A robot camera's intrinsics as recorded (arena.hub.camera_info), keyed by robot.
CAMERA_INFO: Topic[Mapping[str, Any]] = Topic("replay_camera_info", key=lambda i: i["robot"])
STATE_TOPICS = (schemas.GAME_WORLD.topic, schemas.KIOSK.topic)


def _finite(value: Any) -> float | None:
    try:
        return finite_number(value)
    except NumberError:
        return None


def pose_from_message(data: Any) -> RobotPose | None:
    """The `RobotPose` a `/poses` message holds, or None for anything malformed."""
    if not isinstance(data, dict) or not isinstance(data.get("pose"), dict):
        return None
    robot, marker_id, source = data.get("robot"), data.get("marker_id", -1), data.get("source")
    if not isinstance(robot, str) or not 0 < len(robot) <= MAX_NAME:
        return None
    if isinstance(marker_id, bool) or not isinstance(marker_id, int) or source not in SOURCES:
        return None
    x, y, yaw = (_finite(data["pose"].get(k)) for k in ("x", "y", "yaw"))
    t = _finite(data.get("t"))
    seen_t = data.get("seen_t")
    if x is None or y is None or yaw is None or t is None:
        return None
    if seen_t is not None and _finite(seen_t) is None:
        return None
    stale = data.get("stale", False)
    return RobotPose(
        robot,
        marker_id,
        Pose2D(x, y, yaw),
        t,
        SOURCES[source],
        stale=stale is True,
        seen_t=None if seen_t is None else float(seen_t),
    )


def game_from_message(data: Any) -> GameFrame | None:
    """The `GameFrame` a `/game` message holds (snapshot `{}` when the tick had none), or None."""
    if not isinstance(data, dict):
        return None
    tick, events, summary, snapshot = (
        data.get(k) for k in ("tick", "events", "summary", "snapshot")
    )
    if isinstance(tick, bool) or not isinstance(tick, int) or not isinstance(events, list):
        return None
    if not all(isinstance(e, dict) and isinstance(e.get("type"), str) for e in events):
        return None
    if not isinstance(summary, dict) or not (snapshot is None or isinstance(snapshot, dict)):
        return None
    return GameFrame(tick, snapshot or {}, summary, tuple(events))


def _robot_of(topic: str, suffix: str) -> str | None:
    if not (topic.startswith(schemas.ROBOT_CAMERA_PREFIX) and topic.endswith(suffix)):
        return None
    robot = topic[len(schemas.ROBOT_CAMERA_PREFIX) : -len(suffix)]
    return robot if 0 < len(robot) <= MAX_NAME and "/" not in robot else None


def frame_from_message(robot: str, data: Any) -> JpegFrame | None:
    """A robot camera's frame (`foxglove.CompressedImage` with `t` and `pose`), or None."""
    if not isinstance(data, dict) or data.get("format") != "jpeg":
        return None
    encoded, t, pose = data.get("data"), _finite(data.get("t")), data.get("pose")
    if not isinstance(encoded, str) or len(encoded) > MAX_JPEG_BYTES * 4 // 3 + 4 or t is None:
        return None
    try:
        jpeg = base64.b64decode(encoded, validate=True)
    except (binascii.Error, ValueError):
        return None
    if jpeg[:2] != b"\xff\xd8":
        return None
    stamped = None
    if isinstance(pose, dict):
        x, y, yaw = (_finite(pose.get(k)) for k in ("x", "y", "yaw"))
        if x is not None and y is not None and yaw is not None:
            stamped = Pose2D(x, y, yaw)
    return JpegFrame(robot, t, jpeg, stamped)


def decode(message: RecordedMessage) -> tuple[Topic[Any], Any] | None:
    """What to publish for one recorded message (in the reader's thread), or None to skip it."""
    topic, data = message.topic, message.data
    if topic == schemas.POSES.topic:
        pose = pose_from_message(data)
        return None if pose is None else (POSES, pose)
    if topic == schemas.GAME.topic:
        frame = game_from_message(data)
        return None if frame is None else (GAME, frame)
    if topic in STATE_TOPICS:
        if not isinstance(data, dict):
            return None
        return (GAME_WORLD if topic == schemas.GAME_WORLD.topic else KIOSK_SCORES), data
    robot = _robot_of(topic, "/camera_info")
    if robot is not None:
        return None if not isinstance(data, dict) else (CAMERA_INFO, {**data, "robot": robot})
    robot = _robot_of(topic, "/camera")
    if robot is not None:
        jpeg = frame_from_message(robot, data)
        return None if jpeg is None else (ROBOT_FRAMES, jpeg)
    return None


def replayable(topic: str) -> bool:
    """A topic the replay publishes (not `/drive`, nor the overhead cameras' frames)."""
    return (
        topic in (schemas.POSES.topic, schemas.GAME.topic)
        or is_state(topic)
        or _robot_of(topic, "/camera") is not None
    )


def is_state(topic: str) -> bool:
    """A latched topic: its newest message before a position is the state there."""
    return topic in STATE_TOPICS or _robot_of(topic, "/camera_info") is not None


Decoded = tuple[int, Topic[Any], Any]


def _decoded(messages: Iterable[RecordedMessage]) -> list[Decoded]:
    out = []
    for message in messages:
        decoded = decode(message)
        if decoded is not None:
            out.append((message.log_time_ns, *decoded))
    return out


def _take(messages: Iterator[RecordedMessage]) -> list[Decoded]:
    """The next batch, decoded (empty at the end)."""
    while chunk := list(islice(messages, BATCH)):
        batch = _decoded(chunk)
        if batch:
            return batch
    return []


def _read_state(path: Path, topics: list[str]) -> list[Decoded]:
    return _decoded(iter_recording(path, topics))


class Replayer:
    """Plays `path` (its messages of `topics` from `start_ns` on) onto `bus` by `clock`."""

    def __init__(
        self,
        path: Path,
        bus: Bus,
        clock: PlaybackClock,
        start_ns: int,
        topics: Iterable[str] = (schemas.POSES.topic,),
    ) -> None:
        self._path = path
        self._bus = bus
        self.clock = clock
        self._start_ns = start_ns
        self._topics = [t for t in topics if replayable(t)]
        self._state: list[Decoded] = []
        self._pass = 0
        self._pass_from_s = 0.0  # where the current pass starts in the recording
        self._changed = asyncio.Event()
        self.published = 0  # poses
        self.frames = 0  # robot camera frames

    def control(
        self, speed: float | None = None, paused: bool | None = None, seek_s: float | None = None
    ) -> None:
        """Change the speed, pause or resume, or seek (a new pass from there)."""
        position = self.clock.set(speed=speed, paused=paused, seek_s=seek_s)
        if seek_s is not None:
            self._pass += 1
            self._pass_from_s = position
        self._changed.set()

    async def run(self) -> None:
        """Play until cancelled; at the end of the file, wait for a seek."""
        state_topics = [t for t in self._topics if is_state(t)]
        if state_topics:
            self._state = await asyncio.to_thread(_read_state, self._path, state_topics)
        while True:
            current = self._pass
            target = self._start_ns + int(self._pass_from_s * 1e9)
            self._publish_state(target)
            start = max(self._start_ns, target - int(LEAD_S * 1e9))
            messages = iter_recording(self._path, self._topics, start_ns=start)
            while current == self._pass:
                batch = await asyncio.to_thread(_take, messages)
                if not batch:
                    await self._wait_for_change(current)  # the end: only a seek goes on
                    break
                for log_time_ns, topic, value in batch:
                    if log_time_ns < target:
                        self._catch_up(topic, value)
                        continue
                    position = (log_time_ns - self._start_ns) / 1e9
                    if not await self._wait_until(position, current):
                        break
                    self._publish(topic, value)

    def _publish_state(self, target_ns: int) -> None:
        """The newest world, boards and intrinsics at `target_ns`."""
        newest: dict[Any, tuple[Topic[Any], Any]] = {}
        for log_time_ns, topic, value in self._state:
            if log_time_ns > target_ns:
                break
            newest[(topic.name, topic.key(value))] = (topic, value)
        for topic, value in newest.values():
            self._bus.publish(topic, value)

    def _catch_up(self, topic: Topic[Any], value: Any) -> None:
        """Before a seek's position: the game's state, not its news (no events, poses or video:
        those play from the position on)."""
        if topic is GAME and value.snapshot:
            self._bus.publish(GAME, GameFrame(value.tick, value.snapshot, value.summary))

    async def _wait_until(self, position: float, current: int) -> bool:
        while current == self._pass:
            delay = self.clock.wall_delay(position)
            if delay is not None and delay <= 0:
                return True
            self._changed.clear()
            try:
                async with asyncio.timeout(delay):
                    await self._changed.wait()
            except TimeoutError:
                pass
        return False

    async def _wait_for_change(self, current: int) -> None:
        while current == self._pass:
            self._changed.clear()
            await self._changed.wait()

    def _publish(self, topic: Topic[Any], value: Any) -> None:
        self._bus.publish(topic, value)
        if topic is POSES:
            self.published += 1
        elif topic is ROBOT_FRAMES:
            self.frames += 1
