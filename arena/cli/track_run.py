"""The `arena track` loop: frames -> FrameProcessor -> Tracker (with odometry) -> JSON lines."""

from __future__ import annotations

import asyncio
import json
from collections import Counter, defaultdict
from collections.abc import AsyncGenerator, AsyncIterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import cv2
import numpy as np

from arena.config import ArenaConfig, CameraConfig
from arena.model.types import OdometrySample, RobotPose
from arena.tasks import start_task, stop_tasks
from arena.threads import background_executor
from arena.tracking import Tracker
from arena.tracking.odometry_csv import OdometryLog
from arena.vision.camera_model import CameraModel
from arena.vision.frames import Frame, FrameSource, LatestFrame, decode_gray
from arena.vision.processor import FrameProcessor, FrameResult
from arena.vision.status import status_text

# Frames kept while the world frame locks, to be located once it is: the first second at 15 fps.
_REPLAY_LIMIT = 15
# Frames of a file decoded ahead of the one located: a full search takes about twice as long as a
# region search, so with one frame ahead the decoder waits after each region search.
_DECODE_AHEAD = 3


@dataclass
class TrackHistory:
    """What the plot shows: raw camera poses, published poses and the odometry used."""

    camera: dict[str, list[tuple[float, float, float, float]]] = field(
        default_factory=lambda: defaultdict(list)
    )
    published: dict[str, list[RobotPose]] = field(default_factory=lambda: defaultdict(list))
    odometry: tuple[OdometrySample, ...] = ()


def pose_line(frame: int, pose: RobotPose) -> str:
    """The `arena track` JSON line for one robot in one frame (docs/tools.md)."""
    return json.dumps(
        {
            "frame": frame,
            "t": round(pose.t, 6),
            "robot": pose.robot,
            "marker_id": pose.marker_id,
            "x": round(pose.pose.x, 6),
            "y": round(pose.pose.y, 6),
            "yaw": round(pose.pose.yaw, 6),
            "source": pose.source.value,
        }
    )


class OfflineTracker:
    """Runs one source through detection and fusion, writing one line per robot per frame."""

    def __init__(
        self,
        config: ArenaConfig,
        camera: CameraConfig,
        model: CameraModel,
        odometry: OdometryLog | None,
        preview: Path | None = None,
    ) -> None:
        """Prepare the processor and the tracker."""
        self.processor = FrameProcessor(config, camera, model)
        self.tracker = Tracker(config, lambda pose: None)
        self.odometry = odometry.samples if odometry else ()
        self.preview = preview
        self.history = TrackHistory(odometry=self.odometry)
        self.statuses: Counter[str] = Counter()
        self.sources: Counter[str] = Counter()
        self.frames = 0
        self._next_odometry = 0
        self._before_lock: list[tuple[Frame, np.ndarray | None, float, FrameResult]] = []
        self._locked = False

    async def run(self, source: FrameSource, out: TextIO, max_frames: int | None = None) -> str:
        """Process every frame (live sources: the newest each time); return a summary line.

        Frames are read and decoded in a thread ahead of the one located in another, which
        once the world frame is locked also fuses and writes each frame it located (one at a
        time, in order).
        """
        t0: float | None = None
        async for frame, gray in _decoded(_frames(source), 1 if source.live else _DECODE_AHEAD):
            if t0 is None:
                t0 = frame.t if source.live else 0.0
            t = frame.t - t0  # live sources: seconds since the first frame
            result = await asyncio.to_thread(self._locate, frame, gray, t, out)
            if not self._locked:
                await self._before_locked(frame, gray, t, result, out)
            taken = self.frames + len(self._before_lock)
            if max_frames is not None and taken >= max_frames:
                break
        self._flush_unlocated(out)  # the world frame never locked
        return self.summary()

    def _locate(self, frame: Frame, gray: np.ndarray | None, t: float, out: TextIO) -> FrameResult:
        """Locate one frame (worker thread) and, once the world frame is locked, fuse and write
        it there too: fused on the event loop's thread while the next frame was located, its
        Python held the GIL that the worker needs between OpenCV calls (200 1080p frames took
        0.35 s longer, not shorter)."""
        result = self._process(frame, gray, t)
        if self._locked:
            self._consume(frame, result, t, out)
        return result

    async def _before_locked(
        self, frame: Frame, gray: np.ndarray | None, t: float, result: FrameResult, out: TextIO
    ) -> None:
        """A frame processed before the world frame was locked: held, or located with the held
        ones when it completed the lock, or written without poses after the replay window."""
        if not result.origin_locked and len(self._before_lock) < _REPLAY_LIMIT:
            self._before_lock.append((frame, gray, t, result))  # located once locked
        elif result.origin_locked:
            # The frame that completed the lock has no poses yet; it and the held ones get
            # located now, in capture order.
            self._locked = True
            held, self._before_lock = self._before_lock, []
            for early, early_gray, early_t, _ in [*held, (frame, gray, t, result)]:
                await asyncio.to_thread(self._locate, early, early_gray, early_t, out)
        else:
            # Not locked after the replay window: those frames stay without poses.
            self._flush_unlocated(out)
            self._consume(frame, result, t, out)

    def _flush_unlocated(self, out: TextIO) -> None:
        """Write the held frames as they are (no world frame, so no poses)."""
        held, self._before_lock = self._before_lock, []
        for early, _, early_t, lock_result in held:
            self._consume(early, lock_result, early_t, out)

    def _process(self, frame: Frame, gray: np.ndarray | None, t: float) -> FrameResult:
        """Locate robots in one frame (worker thread); undecodable ones are reported corrupt."""
        # Undecodable bytes (no image at all) are corrupt; an unusable image says what it is.
        return self.processor.process_image(frame.image if gray is None else gray, t, frame.seq)

    def _consume(self, frame: Frame, result: FrameResult, t: float, out: TextIO) -> None:
        """Fuse one processed frame (and the odometry up to its time); write its lines."""
        while (
            self._next_odometry < len(self.odometry) and self.odometry[self._next_odometry].t <= t
        ):
            self.tracker.add_odometry(self.odometry[self._next_odometry])
            self._next_odometry += 1
        self.frames += 1
        self.statuses[status_text(result.status, result.detail)] += 1
        for measured in result.poses:
            self.tracker.add_camera_pose(measured)
            p = measured.pose
            self.history.camera[measured.robot].append((t, p.x, p.y, p.yaw))
        self.tracker.tick(t)
        for robot in self.tracker.robots():
            pose = self.tracker.pose_at(robot, t)
            if pose is None:
                continue
            out.write(pose_line(frame.seq, pose) + "\n")
            self.sources[pose.source.value] += 1
            self.history.published[robot].append(pose)
        if self.preview is not None and result.origin_locked and result.observations:
            self._write_preview(frame, result)
            self.preview = None

    def _write_preview(self, frame: Frame, result: FrameResult) -> None:
        """Save the undistorted frame with the detected markers and world axes drawn."""
        from arena.vision.overlay import draw_overlay

        image = frame.image
        if image is None:
            image = cv2.imdecode(np.frombuffer(frame.data or b"", np.uint8), cv2.IMREAD_COLOR)
        assert image is not None, "the preview frame was decoded once already"
        model = self.processor.camera_model.for_size(image.shape[1], image.shape[0])
        drawn = draw_overlay(image, result, self.processor.world, model)
        if not cv2.imwrite(str(self.preview), drawn):
            raise OSError(f"cannot write {self.preview}")

    def summary(self) -> str:
        """Frames, poses by source, frame statuses and what the tracker refused."""
        sources = ", ".join(f"{n} {s}" for s, n in sorted(self.sources.items())) or "none"
        statuses = ", ".join(f"{n} {s!r}" for s, n in self.statuses.most_common())
        verdicts = self.tracker.stats.verdicts
        refused = verdicts.get("rejected", 0) + verdicts.get("too_old", 0)
        return (
            f"track: {self.frames} frames ({statuses or 'none'}); poses written: {sources}; "
            f"camera poses refused by the gate: {refused}"
        )


async def _frames(source: FrameSource) -> AsyncGenerator[Frame, None]:
    """Every frame of a file source; the newest frame each time of a live one."""
    if not source.live:
        async for frame in source.frames():
            yield frame
        return
    latest = LatestFrame(source)
    await latest.start()
    try:
        while (newest := await latest.get()) is not None:
            yield newest
    finally:
        await latest.stop()


async def _decoded(
    frames: AsyncGenerator[Frame, None], ahead: int = 1
) -> AsyncIterator[tuple[Frame, np.ndarray | None]]:
    """The frames with their grayscale pixels, read in order and decoded in threads, up to
    `ahead` frames before the one taken (1 for a live source, whose next frame should be the
    newest). Frames decode side by side: decoding a 1080p JPEG takes longer than locating
    markers in it between full searches, so one decoding thread kept the locating one waiting.
    Decoding ahead, those threads run at a lower priority than the one locating, which takes
    the frames in order: on two cores, among three busy threads, its frames took half as long
    again as in one thread alone, and the decoders, a few frames ahead, can wait.
    """
    slots = asyncio.Semaphore(ahead)
    decoding: asyncio.Queue[
        tuple[Frame, asyncio.Future[tuple[np.ndarray | None, float]]] | Exception | None
    ] = asyncio.Queue()
    loop = asyncio.get_running_loop()
    decoders = (
        background_executor(ahead, "arena-track-decode")
        if ahead > 1
        else ThreadPoolExecutor(1, thread_name_prefix="arena-track-decode")
    )

    async def produce() -> None:
        """Fetch frames and start decoding them while a slot is free; None at the end, or the
        error."""
        try:
            while True:
                await slots.acquire()
                frame = await anext(frames, None)
                if frame is None:
                    break
                decoding.put_nowait((frame, loop.run_in_executor(decoders, decode_gray, frame)))
        except Exception as err:  # raised where the frames are taken
            decoding.put_nowait(err)
            return
        decoding.put_nowait(None)

    producer = start_task(produce(), "arena-track-decode")
    try:
        while (item := await decoding.get()) is not None:
            if isinstance(item, Exception):
                raise item
            frame, pending = item
            gray, _ = await pending
            slots.release()
            yield frame, gray
    finally:
        await stop_tasks(producer)
        while not decoding.empty():  # decodes still running end in their threads; not awaited
            left = decoding.get_nowait()
            if isinstance(left, tuple):
                left[1].cancel()
        decoders.shutdown(wait=False, cancel_futures=True)
        await frames.aclose()
