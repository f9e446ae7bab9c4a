"""The live per-camera task: source -> decode and FrameProcessor in a worker thread -> callbacks."""

from __future__ import annotations

import asyncio
import logging
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from arena.config import ArenaConfig, CameraConfig
from arena.model.types import CameraPose, JpegFrame
from arena.tasks import start_task, stop_tasks
from arena.threads import background_executor
from arena.vision import edges
from arena.vision.frames import Frame, FrameSource, LatestFrame, SourceStatus, decode_gray
from arena.vision.preview import Preview
from arena.vision.processor import FrameProcessor, FrameResult
from arena.vision.status import CameraFacts, CameraStatus, camera_status

_LOGGER = logging.getLogger(__name__)
STATS_INTERVAL_S = 0.5
_FPS_WINDOW_S = 1.0  # fps is measured over the frames of the last second
TIMINGS_KEPT = 4096  # frames whose FrameTiming is kept: over two minutes at 30 fps


@dataclass(frozen=True, slots=True)
class Decoded:
    """A frame's grayscale pixels (None: not an image) and when and at what cost they came."""

    gray: np.ndarray | None
    started: float  # time.monotonic() when decoding began
    done: float
    cpu_ms: float  # the decoding thread's CPU time


@dataclass(frozen=True, slots=True)
class FrameTiming:
    """Where one processed frame's time went: instants on time.monotonic(), CPU in milliseconds.

    capture (`t`) -> arrived (the source has the whole frame) -> started (a thread begins to
    decode it) -> decoded -> processed (detected and located, in the worker) -> published (its
    poses handed out on the event loop). The CPU times are the decoding and the worker thread's
    own, which a busy machine inflates far less than the wall times.
    """

    seq: int
    t: float
    arrived: float
    started: float
    decoded: float
    processed: float
    published: float
    decode_cpu_ms: float
    process_cpu_ms: float


@dataclass(frozen=True, slots=True)
class Placement:
    """What placed a camera in the world at its last lock: the floor markers its one PnP used
    (the frame's and the mapped ones), those seen but left out (not where the map has them), and
    the RMS reprojection error of the markers it used (pixels)."""

    markers: tuple[int, ...]
    map_markers: tuple[int, ...]  # the mapped ones among `markers`
    left_out: tuple[int, ...]
    reprojection_px: float


@dataclass(frozen=True, slots=True)
class CameraStats:
    """What the operator console shows per camera; times in milliseconds."""

    camera: str
    status: CameraStatus
    detail: str  # with the status: "origin marker 10", why the source failed, ...
    source_status: SourceStatus
    fps: float
    decode_ms: float
    detect_ms: float
    locate_ms: float
    latency_ms: float  # capture to poses handed out, last frame
    frames: int
    dropped_frames: int
    markers_seen: int
    origin_locked: bool
    reconnects: int
    errors: int
    bad_frames: int = 0  # frames that were no usable image: corrupt JPEG, wrong size or type
    bad_parts: int = 0  # stream parts dropped before decoding: garbage, oversized, bad length
    frame: str = ""  # the world frame: "origin_marker", "corner_markers" or "camera"
    # With the `camera` frame, once locked: the floor rectangle it sees whole (x0, y0, x1, y1).
    footprint_m: tuple[float, float, float, float] | None = None
    # Once its world frame is locked: the floor it sees, its image's border laid on the floor
    # (world x, y in metres, around the image), from its locked extrinsics and intrinsics.
    view_m: tuple[tuple[float, float], ...] | None = None
    # Once its world frame is locked: which markers placed it and how well they agree.
    placement: Placement | None = None


NOT_CALIBRATED_HINT = "set cameras.calibration (arena calibrate capture, then arena calibrate run)"


class CameraTask:
    """One camera, live: reads its source, processes frames off the loop, reports poses and stats."""

    def __init__(
        self,
        config: ArenaConfig,
        camera: CameraConfig,
        on_camera_pose: Callable[[CameraPose], None],
        on_stats: Callable[[CameraStats], None],
        *,
        on_jpeg: Callable[[JpegFrame], None] | None = None,
        source: FrameSource | None = None,
        processor: FrameProcessor | None = None,
        stats_interval_s: float = STATS_INTERVAL_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Prepare the task; the source defaults to the camera's configured one."""
        self.config = config
        self.camera = camera
        self._on_pose = on_camera_pose
        self._on_stats = on_stats
        self._on_jpeg = on_jpeg  # each processed frame that came as a JPEG, as it came
        self._source = source
        self._processor = processor
        self._stats_interval = stats_interval_s
        self._clock = clock
        self._latest: LatestFrame | None = None
        self._executor: ThreadPoolExecutor | None = None
        self._decoder: ThreadPoolExecutor | None = None
        self._searcher: ThreadPoolExecutor | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self._refresh = False
        self._done: deque[float] = deque()
        self._last: FrameResult | None = None
        self._latency_ms = 0.0
        self._frames = 0
        self._errors = 0
        self._bad_frames = 0
        self._bad_parts_at_frame = 0  # the source's bad part count when a frame last got through
        self._finished = False
        self._decode_ms = 0.0
        self._source_error = ""
        self.preview = Preview()
        self._timings: deque[FrameTiming] = deque(maxlen=TIMINGS_KEPT)

    @property
    def processor(self) -> FrameProcessor | None:
        """The frame processor (None before start)."""
        return self._processor

    async def start(self) -> None:
        """Open the source and processor (CalibrationError/SourceError propagate) and run.

        A camera without a calibration file only reports that it is not calibrated: a freshly
        written arena.toml serves before its camera is calibrated.
        """
        if self._tasks:
            return
        if self._processor is None and self.camera.calibration is None:
            self._tasks = [start_task(self._stats_loop(), f"camera stats {self.camera.name}")]
            self._report()
            return
        if self._source is None:
            from arena.vision.sources import source_for_camera

            self._source = source_for_camera(self.camera, self.config.path.parent)
        if self._processor is None:
            self._processor = FrameProcessor(self.config, self.camera)
        _LOGGER.info(
            "camera %s: looking for %s markers, world frame %s",
            self.camera.name,
            self.config.dictionary,
            self.config.world.frame,
        )
        # The worker decodes and locates; the decoder decodes a frame that came while it was busy.
        self._executor = ThreadPoolExecutor(1, thread_name_prefix=f"camera {self.camera.name}")
        self._decoder = ThreadPoolExecutor(1, thread_name_prefix=f"decode {self.camera.name}")
        # The whole-frame searches for new markers, below the worker: frames do not wait for them.
        self._searcher = background_executor(1, f"search {self.camera.name}")
        processor = self._processor
        await asyncio.get_running_loop().run_in_executor(
            self._executor, processor.run_full_searches_in, self._searcher
        )
        # The edge fit's kernels load (or compile, the first time) ahead of the first frame, and
        # before start returns: what numba builds (about a second's worth of objects) then exists
        # when the server freezes start-up's objects out of the collector's full passes
        # (arena.app.memory), which otherwise walk it while frames are processed.
        await asyncio.get_running_loop().run_in_executor(self._executor, edges.warm_up)
        self._latest = LatestFrame(self._source, self._clock)
        await self._latest.start()
        self._tasks = [
            start_task(self._frames_loop(), f"camera {self.camera.name}"),
            start_task(self._stats_loop(), f"camera stats {self.camera.name}"),
        ]

    async def stop(self) -> None:
        """Cancel every task of this camera and wait for them (and the worker thread)."""
        tasks, self._tasks = self._tasks, []
        await stop_tasks(*tasks)
        if self._latest is not None:
            await self._latest.stop()
        for executor in (self._executor, self._decoder, self._searcher):
            if executor is not None:
                await asyncio.to_thread(executor.shutdown, wait=True)
        self._executor = self._decoder = self._searcher = None

    def timings(self) -> tuple[FrameTiming, ...]:
        """The stage times of the last TIMINGS_KEPT processed frames, oldest first."""
        return tuple(self._timings)

    def refresh_world(self) -> None:
        """Re-estimate the world frame from the next good frames (the seed's 'r' key)."""
        self._refresh = True

    def stats(self) -> CameraStats:
        """The current statistics."""
        source = self._source
        last = self._last
        source_status = source.status if source is not None else SourceStatus.CONNECTING
        now = self._clock()
        if self._done and now - self._done[-1] > _FPS_WINDOW_S:
            self._done.clear()  # nothing processed for a while: no rate to show
        fps = 0.0
        if len(self._done) >= 2 and self._done[-1] > self._done[0]:
            fps = (len(self._done) - 1) / (self._done[-1] - self._done[0])
        bad_parts = getattr(source, "bad_parts", 0)
        arrived = self._latest.arrived_t if self._latest is not None else None
        status, detail = camera_status(
            CameraFacts(
                source_error=self._source_error,
                finished=self._finished,
                source_status=source_status,
                live=source is not None and source.live,
                last=None if last is None else (last.status, last.detail),
                unusable_parts=bad_parts - self._bad_parts_at_frame,
                processing=bool(self._done),
                since_frame_s=None if arrived is None else now - arrived,
            )
        )
        if status == CameraStatus.STALLED:
            fps = 0.0  # the rate of the last second is not the rate now
        if self._processor is None and self.camera.calibration is None:
            status, detail = CameraStatus.NOT_CALIBRATED, NOT_CALIBRATED_HINT
        return CameraStats(
            camera=self.camera.name,
            status=status,
            detail=detail,
            source_status=source_status,
            fps=fps,
            decode_ms=self._decode_ms,
            detect_ms=last.detect_ms if last else 0.0,
            locate_ms=last.locate_ms if last else 0.0,
            latency_ms=self._latency_ms,
            frames=self._frames,
            dropped_frames=self._latest.dropped if self._latest else 0,
            markers_seen=last.markers_seen if last else 0,
            origin_locked=bool(last and last.origin_locked),
            reconnects=source.reconnects if source is not None else 0,
            errors=self._errors,
            bad_frames=self._bad_frames,
            bad_parts=bad_parts,
            frame=self.config.world.frame,
            footprint_m=self._footprint(),
            view_m=self._view(),
            placement=self._placement(),
        )

    def _placement(self) -> Placement | None:
        """The locked world frame's markers and error (the `camera` frame has no floor markers)."""
        world = self._processor.world if self._processor is not None else None
        if world is None:
            return None
        mapped = set(self.config.world.map_markers)
        return Placement(
            markers=world.markers,
            map_markers=tuple(m for m in world.markers if m in mapped),
            left_out=world.outliers,
            reprojection_px=round(world.reprojection_px, 3),
        )

    def _view(self) -> tuple[tuple[float, float], ...] | None:
        """The floor outline, rounded to the millimetre (it is for the map)."""
        outline = self._processor.floor_outline() if self._processor is not None else None
        if outline is None:
            return None
        return tuple((round(x, 3), round(y, 3)) for x, y in outline)

    def _footprint(self) -> tuple[float, float, float, float] | None:
        """The locked `camera` frame's footprint, rounded to the millimetre."""
        world = self._processor.world if self._processor is not None else None
        if world is None or world.footprint_m is None:
            return None
        x0, y0, x1, y1 = (round(v, 3) for v in world.footprint_m)
        return (x0, y0, x1, y1)

    async def _frames_loop(self) -> None:
        """Process frames: one worker job decodes and locates a frame that finds the worker idle;
        a frame that arrives while the worker is busy is decoded meanwhile in the decode thread.
        """
        assert self._latest is not None and self._processor is not None
        loop = asyncio.get_running_loop()
        upcoming = await self._next_frame(None)
        while upcoming is not None:
            frame, arrived, decoded = upcoming
            if self._refresh:
                self._refresh = False
                self._processor.refresh_world()
            processing = loop.run_in_executor(self._executor, self._process, frame, decoded)
            prefetch = asyncio.ensure_future(self._next_frame(processing))
            try:
                result, decoded, processed, process_cpu_ms = await processing
            except asyncio.CancelledError:
                prefetch.cancel()
                raise
            except Exception:
                # A processor bug on one frame must not end the camera.
                self._errors += 1
                _LOGGER.exception("camera %s: frame %d failed", self.camera.name, frame.seq)
            else:
                self._publish(frame, result, (decoded.done - decoded.started) * 1e3)
                self._timings.append(
                    FrameTiming(
                        frame.seq,
                        frame.t,
                        arrived,
                        decoded.started,
                        decoded.done,
                        processed,
                        time.monotonic(),
                        decoded.cpu_ms,
                        process_cpu_ms,
                    )
                )
            upcoming = await prefetch
        _LOGGER.info("camera %s: source ended", self.camera.name)
        self._finished = True
        self._report()

    async def _next_frame(
        self, busy: asyncio.Future[Any] | None
    ) -> tuple[Frame, float, Decoded | None] | None:
        """The newest frame; decoded in the decode thread if the worker is still `busy` with the
        previous one (else the worker decodes it in the same job, one thread hop fewer)."""
        assert self._latest is not None
        try:
            frame = await self._latest.get()
        except Exception as err:
            # The source cannot work at all (a video file that does not open): say so, stop.
            _LOGGER.error("camera %s: %s", self.camera.name, err)
            self._source_error = str(err) or type(err).__name__
            return None
        if frame is None:
            return None
        arrived = self._latest.taken_arrived_t
        if busy is None or busy.done():
            return frame, arrived, None
        loop = asyncio.get_running_loop()
        return frame, arrived, await loop.run_in_executor(self._decoder, _decode, frame)

    def _publish(self, frame: Frame, result: FrameResult, decode_ms: float) -> None:
        """Hand out a processed frame's poses and update the statistics."""
        for pose in result.poses:
            _call(self._on_pose, pose)
        now = self._clock()
        self._latency_ms = (now - frame.t) * 1e3
        self._decode_ms = decode_ms + result.decode_ms
        self._done.append(now)
        while now - self._done[0] > _FPS_WINDOW_S:
            self._done.popleft()
        self._frames += 1
        if not result.usable:
            self._bad_frames += 1
        self._bad_parts_at_frame = getattr(self._source, "bad_parts", 0)
        self._last = result
        self.preview.offer(frame, result)
        data = frame.data
        if self._on_jpeg is not None and data is not None and data[:2] == b"\xff\xd8":
            _call(self._on_jpeg, JpegFrame(self.camera.name, frame.t, data))

    def _process(
        self, frame: Frame, decoded: Decoded | None
    ) -> tuple[FrameResult, Decoded, float, float]:
        """Decode (unless done already) and locate robots in one frame (worker thread); also
        when it was done and the CPU milliseconds the location took."""
        assert self._processor is not None
        if decoded is None:
            decoded = _decode(frame)
        cpu = time.thread_time()
        # Undecodable bytes (no image at all) are corrupt; an unusable image says what it is.
        image = frame.image if decoded.gray is None else decoded.gray
        result = self._processor.process_image(image, frame.t, frame.seq)
        return result, decoded, time.monotonic(), (time.thread_time() - cpu) * 1e3

    async def _stats_loop(self) -> None:
        """Report statistics every interval, frames or not (an offline camera too)."""
        while True:
            await asyncio.sleep(self._stats_interval)
            self._report()

    def _report(self) -> None:
        _call(self._on_stats, self.stats())


def _decode(frame: Frame) -> Decoded:
    """A frame's grayscale pixels, timed (in the thread that decodes it)."""
    started, cpu = time.monotonic(), time.thread_time()
    gray, _ = decode_gray(frame)
    return Decoded(gray, started, time.monotonic(), (time.thread_time() - cpu) * 1e3)


def _call(callback: Callable[[Any], None], value: Any) -> None:
    """Hand `value` to a subscriber; its failure is logged, never propagated into the camera."""
    try:
        callback(value)
    except Exception:
        _LOGGER.exception("camera callback failed for %r", value)
