"""A recording played back onto the bus at its own spacing in time, as if it were live.

The file is read in a worker thread a batch at a time (never on the loop); the loop waits until the
playback clock reaches each message and publishes it. A seek starts a new pass from the new
position; pausing holds the clock and the pass with it.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Iterator
from itertools import islice
from pathlib import Path
from typing import Any

from arena.bus import POSES, Bus
from arena.model.numbers import NumberError, finite_number
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena.recording.playback import PlaybackClock
from arena.recording.reader import RecordedMessage, iter_recording

_LOGGER = logging.getLogger(__name__)

BATCH = 512
MAX_NAME = 64
SOURCES = {s.value: s for s in PoseSource}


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


def _take(messages: Iterator[RecordedMessage]) -> list[RecordedMessage]:
    return list(islice(messages, BATCH))


class Replayer:
    """Plays `path` (its messages from `start_ns` on) onto `bus` by `clock`."""

    def __init__(self, path: Path, bus: Bus, clock: PlaybackClock, start_ns: int) -> None:
        self._path = path
        self._bus = bus
        self.clock = clock
        self._start_ns = start_ns
        self._pass = 0
        self._pass_from_s = 0.0  # where the current pass starts in the recording
        self._changed = asyncio.Event()
        self.published = 0
        self.skipped = 0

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
        while True:
            current = self._pass
            start = self._start_ns + int(self._pass_from_s * 1e9)
            messages = iter_recording(self._path, ("/poses",), start_ns=start)
            while current == self._pass:
                batch = await asyncio.to_thread(_take, messages)
                if not batch:
                    await self._wait_for_change(current)  # the end: only a seek goes on
                    break
                for message in batch:
                    position = (message.log_time_ns - self._start_ns) / 1e9
                    if not await self._wait_until(position, current):
                        break
                    self._publish(message)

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

    def _publish(self, message: RecordedMessage) -> None:
        pose = pose_from_message(message.data)
        if pose is None:
            self.skipped += 1
            return
        self._bus.publish(POSES, pose)
        self.published += 1
