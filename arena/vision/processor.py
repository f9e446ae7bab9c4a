"""Per-camera frame processing: decode, detect, lock the world frame, locate robots.

Synchronous by design: the live pipeline runs `process_image` in a worker thread, one
FrameProcessor per camera (it keeps state between frames: the world lock and the last markers).
"""

from __future__ import annotations

import logging
import time
from concurrent.futures import Executor, Future
from dataclasses import dataclass

import cv2
import numpy as np

from arena.config import ArenaConfig, CameraConfig
from arena.config.calibration import CalibrationError
from arena.model.fusion import expected_error
from arena.model.types import CameraPose, MarkerObservation
from arena.vision.camera_model import CameraModel, FrameSizeError
from arena.vision.detect import (
    Detection,
    FilteredDetections,
    MarkerDetector,
    filter_configured,
    regions_around,
    side_lengths,
)
from arena.vision.floor import floor_outline
from arena.vision.floor_map import FloorMap, MapView
from arena.vision.frames import gray_from_bytes, gray_from_image
from arena.vision.locate import locate_robots
from arena.vision.lock import CameraFrameLock, MapCapture, WorldLock
from arena.vision.moved import MoveWatch
from arena.vision.overlay import draw_overlay
from arena.vision.status import CameraStatus
from arena.vision.world import WorldFrame

__all__ = ["FrameProcessor", "FrameResult", "draw_overlay"]

_LOGGER = logging.getLogger(__name__)

# A marker unseen for this many frames is no longer looked for around its last position.
RECOVER_FRAMES = 15
# A marker's motion is taken from its last two detections if they are at most this many frames
# apart; further apart (it was lost in between) it is expected where it was last seen.
MOTION_FRAMES = 2
# Every this many frames the whole frame is searched (new markers); in between only around the
# markers seen recently. A new robot is found within this many frames (1/6 s at 30 fps).
FULL_SEARCH_EVERY = 5


@dataclass(frozen=True)
class FrameResult:
    """What one frame gave: robot poses, configured markers, counters, status and timings."""

    frame: int
    t: float
    poses: tuple[CameraPose, ...]
    observations: tuple[MarkerObservation, ...]
    markers_seen: int
    ignored_ids: int
    duplicate_ids: int
    origin_locked: bool
    status: CameraStatus
    decode_ms: float
    detect_ms: float
    locate_ms: float
    usable: bool = True  # False: not an image this camera can use (corrupt, wrong size or type)
    detail: str = ""  # what the status alone does not say: the missing marker, the wrong size


class FrameProcessor:
    """Turns one camera's frames into robot poses in the world frame."""

    def __init__(
        self,
        config: ArenaConfig,
        camera: CameraConfig,
        camera_model: CameraModel | None = None,
        *,
        lock_frames: int = 10,
        full_search_every: int = FULL_SEARCH_EVERY,
        floor_map: FloorMap | None = None,
    ) -> None:
        """Load the calibration (unless given) and build the detectors.

        `lock_frames` good frames are averaged for the world frame; `full_search_every` > 1
        searches only around recent markers in between full-frame searches (1: every frame is
        searched whole); `floor_map`: the mapped floor markers, which place the camera too.
        """
        if camera_model is None:
            if camera.calibration is None:
                raise CalibrationError(f"camera {camera.name!r} has no calibration file")
            camera_model = CameraModel.load(camera.calibration)
        self.config = config
        self.camera = camera
        self.camera_model = camera_model
        self.detector = MarkerDetector(config.dictionary)
        self._robots = {r.marker_id: r for r in config.robots}
        self._wanted = frozenset(self._robots) | frozenset(config.world.all_floor_marker_ids())
        self._lock_frames = lock_frames
        self._lock: WorldLock | CameraFrameLock = (
            CameraFrameLock(self._robots, self.detector, lock_frames)
            if config.world.frame == "camera"
            else WorldLock(config.world, self.detector, lock_frames, self._wanted, floor_map)
        )
        self.floor_map = floor_map
        self._move_watch = MoveWatch()
        self._new_map: tuple[FloorMap] | None = None  # set by another thread, taken by this one
        self._capture: MapCapture | None = None
        self._capture_request: tuple[int, Future[MapView]] | None = None
        self._capture_future: Future[MapView] | None = None
        self._full_search_every = max(1, full_search_every)
        self._since_full = 0
        self._missed = False  # a robot was missed in its region: search the whole next frame
        self._robots_seen: set[int] = set()  # robot markers the last search found
        self._last_full = FilteredDetections((), 0, 0, 0)
        self._full_executor: Executor | None = None
        self._aside_detector: MarkerDetector | None = None  # its own OpenCV detector object
        self._full_pending: Future[list[Detection]] | None = None
        self._recent: dict[int, tuple[Detection, int]] = {}
        self._before: dict[int, tuple[Detection, int]] = {}  # the detection before the recent one
        self._last_seq: int | None = None  # the frame _detect last ran on
        self._models: dict[tuple[int, int], CameraModel] = {}
        self._half: np.ndarray | None = None
        self.world: WorldFrame | None = None
        self._refresh_requested = False
        self._frame_model: CameraModel | None = None  # the intrinsics of the last frame's size
        self._outline: tuple[WorldFrame, tuple[tuple[float, float], ...] | None] | None = None

    def run_full_searches_in(self, executor: Executor | None) -> None:
        """Run the whole-frame searches between tracked frames in `executor` (None: in the
        processing thread, in the frame they search; call from the processing thread).

        Aside, a frame with tracked markers waits only for them: the search's marker
        candidates join a later frame, which looks for the new ones around where they were.
        That frame's poses are the same, a new robot is seen a frame or two later, and the
        frames that searched the whole frame are no longer the slow ones (the live path's
        p99). Offline tracking keeps the searches in their frames: its output must not depend
        on how threads ran.
        """
        self._full_executor = executor
        self._full_pending = None
        if executor is not None and self._aside_detector is None:
            self._aside_detector = MarkerDetector(self.config.dictionary)

    def floor_outline(self) -> tuple[tuple[float, float], ...] | None:
        """The floor polygon this camera sees (world metres), once its world frame is locked."""
        world, model = self.world, self._frame_model
        if world is None or model is None:
            return None
        if self._outline is None or self._outline[0] is not world:
            self._outline = (world, floor_outline(world.world_to_camera, model))
        return self._outline[1]

    def refresh_world(self) -> None:
        """Drop the locked world frame and estimate it again from the next good frames.

        Safe to call from another thread than the one processing frames: the gathered
        corners are reset by the processing thread at its next frame.
        """
        self._refresh_requested = True
        self.world = None

    def set_floor_map(self, floor_map: FloorMap) -> None:
        """Place the camera by this map from now on: the world frame is locked again.
        Safe to call from another thread (taken at the next frame)."""
        self._new_map = (floor_map,)

    def start_mapping(self, frames: int) -> Future[MapView]:
        """Gather careful floor-marker corners over the next `frames` frames (from any thread);
        the future gives the camera's view for the map (a request before it ends replaces it)."""
        future: Future[MapView] = Future()
        self._capture_request = (frames, future)
        return future

    def _take_requests(self) -> None:
        """What other threads asked for since the last frame (the processing thread)."""
        new_map, self._new_map = self._new_map, None
        if new_map is not None and self.config.world.frame != "camera":
            self.floor_map = new_map[0]
            self._lock = WorldLock(
                self.config.world, self.detector, self._lock_frames, self._wanted, self.floor_map
            )
            self.world = None
        request, self._capture_request = self._capture_request, None
        if request is not None:
            frames, future = request
            if self._capture_future is not None:
                self._capture_future.cancel()
            self._capture = MapCapture(self.config.world, self.detector, frames)
            self._capture_future = future

    def _capture_step(self, gray: np.ndarray, found: list[Detection], model: CameraModel) -> None:
        """One frame of a mapping capture, and its view handed over when it is complete."""
        capture, future = self._capture, self._capture_future
        if capture is None or future is None:
            return
        capture.step(gray, found)
        if capture.done:
            self._capture = self._capture_future = None
            if not future.cancelled():
                future.set_result(capture.view(self.camera.name, model))

    def process_encoded(self, data: bytes, t: float, seq: int) -> FrameResult:
        """Decode an encoded image (grayscale) and process it; a broken one is 'corrupt frame'."""
        start = time.perf_counter()
        gray = gray_from_bytes(data)
        decode_ms = (time.perf_counter() - start) * 1e3
        if gray is None:
            return self._empty(seq, t, CameraStatus.CORRUPT_FRAME, decode_ms)
        return self._process_gray(gray, t, seq, decode_ms)

    def process_image(self, image: np.ndarray | None, t: float, seq: int) -> FrameResult:
        """Process a decoded gray, BGR or BGRA image; None (an undecodable frame) is corrupt."""
        start = time.perf_counter()
        if image is None or image.ndim not in (2, 3) or image.size == 0:
            return self._empty(seq, t, CameraStatus.CORRUPT_FRAME, 0.0)
        if image.dtype != np.uint8:
            unsupported = f"type {image.dtype}"
            return self._empty(seq, t, CameraStatus.UNSUPPORTED_IMAGE, 0.0, unsupported)
        gray = gray_from_image(image)
        if gray is None:
            unsupported = f"{image.shape[2]} channels"
            return self._empty(seq, t, CameraStatus.UNSUPPORTED_IMAGE, 0.0, unsupported)
        return self._process_gray(gray, t, seq, (time.perf_counter() - start) * 1e3)

    def _model_for(self, width: int, height: int) -> CameraModel:
        """The intrinsics for this frame size (cached; FrameSizeError on an aspect mismatch)."""
        model = self._models.get((width, height))
        if model is None:
            model = self.camera_model.for_size(width, height)
            if self.camera_model.width is None:
                # A file without an image size: the first frame that fits it gives the size.
                self.camera_model = model
            self._models[(width, height)] = model
        return model

    def _process_gray(self, gray: np.ndarray, t: float, seq: int, decode_ms: float) -> FrameResult:
        """Everything after decoding."""
        height, width = gray.shape[:2]
        try:
            model = self._model_for(width, height)
        except FrameSizeError as err:
            return self._empty(seq, t, CameraStatus.WRONG_FRAME_SIZE, decode_ms, str(err))
        self._frame_model = model
        start = time.perf_counter()
        self._take_requests()
        if self._refresh_requested:
            self._refresh_requested = False
            self._lock.reset()
        world = self.world  # one snapshot: refresh_world may run in another thread
        if world is None:
            return self._lock_step(gray, model, t, seq, decode_ms, start)
        filtered = self._filter(*self._detect(gray, seq))
        self._remember(filtered.markers, seq)
        self._capture_step(gray, list(filtered.markers), model)
        if self._moved(world, filtered.markers, model):
            return self._lock_step(gray, model, t, seq, decode_ms, start)
        detected = time.perf_counter()
        located = locate_robots(list(filtered.markers), self._robots, world.world_to_camera, model)
        sides, borders = _sides_and_borders([m.detection for m in located], width, height)
        poses = tuple(
            CameraPose(
                m.robot.name,
                m.robot.marker_id,
                m.pose,
                t,
                seq,
                self.camera.name,
                *expected_error(m.robot.marker_size_m, side, border),
            )
            for m, side, border in zip(located, sides, borders, strict=True)
        )
        done = time.perf_counter()
        return FrameResult(
            frame=seq,
            t=t,
            poses=poses,
            observations=_observations(filtered.markers),
            markers_seen=filtered.seen,
            ignored_ids=filtered.ignored_ids,
            duplicate_ids=filtered.duplicate_ids,
            origin_locked=True,
            status=CameraStatus.OK,
            decode_ms=decode_ms,
            detect_ms=(detected - start) * 1e3,
            locate_ms=(done - detected) * 1e3,
        )

    def _moved(self, world: WorldFrame, markers: tuple[Detection, ...], model: CameraModel) -> bool:
        """Whether the camera moved since its lock (every floor marker that placed it off its
        place for a while): if so its world frame is locked again from the next frames."""
        if not isinstance(self._lock, WorldLock):
            return False  # the `camera` frame is the camera's own
        if not self._move_watch.step(world, self._lock.estimator.layout, markers, model):
            return False
        _LOGGER.warning(
            "camera %s: the floor markers %s are no longer where its world frame has them (the"
            " camera moved?): placing it again",
            self.camera.name,
            list(world.markers),
        )
        self._lock.reset()
        self.world = None
        return True

    def _detect(self, gray: np.ndarray, seq: int) -> tuple[list[Detection], bool]:
        """Full search at half resolution, or a search around recently seen markers.

        The region search runs between full searches (at most `full_search_every` - 1 frames in
        a row), or on every frame with known markers while the full searches run aside: a new
        marker is found by the next full search. A robot seen in the last frame but missed in
        its region (it jumped, or something covers it) makes the next frame a full search (or
        starts one aside). After a full search, robots seen in the last RECOVER_FRAMES frames but
        missed now are looked for again at full resolution around their last position (a
        blurred or badly lit marker the half-size search lost). Also says whether the search
        was a full one (its counts of unknown and duplicated ids stand until the next).
        """
        self._since_full += 1
        previous, self._last_seq = self._last_seq, seq
        recent = [
            (d, when) for d, when in self._recent.values() if 0 <= seq - when <= RECOVER_FRAMES
        ]
        due = self._since_full >= self._full_search_every or self._missed
        if recent and (not due or self._full_executor is not None):
            candidates = self._full_aside(gray, due)
            found = self._find_recent(gray, recent, seq, previous, candidates)
            robots = self._robots.keys() & {d.marker_id for d in found}
            self._missed = bool(self._robots_seen - robots)
            self._robots_seen = robots
            return found, False
        self._since_full = 0
        self._missed = False
        found = self._search_full(gray)
        seen = {d.marker_id for d in found}
        lost = [d for d, _ in recent if d.marker_id not in seen and d.marker_id in self._robots]
        if lost:
            again = self.detector.search_regions(gray, regions_around(lost, gray.shape))
            found += self.detector.refine(gray, [d for d in again if d.marker_id not in seen])
        self._robots_seen = self._robots.keys() & {d.marker_id for d in found}
        return found, True

    def _full_aside(self, gray: np.ndarray, due: bool) -> list[Detection] | None:
        """The candidates of the full search done aside since the last frame, if one is; a new
        one started on this frame if it is due and none is running."""
        pending, candidates = self._full_pending, None
        if pending is not None and pending.done():
            self._full_pending = None
            try:
                candidates = pending.result()
            except Exception:  # a bug in one search must not end the camera's tracking
                _LOGGER.exception("camera %s: a full search failed", self.camera.name)
        if due and self._full_pending is None and self._full_executor is not None:
            self._since_full = 0
            self._missed = False
            self._full_pending = self._full_executor.submit(self._search_half, gray)
        return candidates

    def _filter(self, detections: list[Detection], full: bool) -> FilteredDetections:
        """The configured markers seen once. Between full searches unknown and duplicated
        markers are not looked for: the last full search's counts stand, and an id it saw
        twice stays dropped (a copy outside the searched regions is still there)."""
        filtered = filter_configured(detections, self._wanted)
        if full:
            self._last_full = filtered
            return filtered
        last = self._last_full
        return FilteredDetections(
            markers=tuple(m for m in filtered.markers if m.marker_id not in last.duplicated),
            seen=filtered.seen + last.ignored_ids,
            ignored_ids=last.ignored_ids,
            duplicate_ids=last.duplicate_ids,
            duplicated=last.duplicated,
        )

    def _find_recent(
        self,
        gray: np.ndarray,
        recent: list[tuple[Detection, int]],
        seq: int,
        previous: int | None,
        candidates: list[Detection] | None = None,
    ) -> list[Detection]:
        """The `recent` markers (each with the frame it was last seen in) in this frame: those
        of the previous frame followed to where their motion puts them (no search: ~1.5 ms less
        a frame), the others and those not found there searched for around where they were last
        seen. A full search's `candidates` from a frame before are searched for around where
        it saw them, unless they are recent."""
        expected = [self._expected(d, when, seq) for d, when in recent if when == previous]
        lost = [d for d, when in recent if when != previous]
        followed, missed = self.detector.follow(gray, expected)
        lost += [self._recent[d.marker_id][0] for d in missed]
        if candidates is not None:
            lost += self._new_candidates(candidates, recent)
        if not lost:
            return followed
        have = {d.marker_id for d in followed}
        searched = self.detector.refine(gray, self._search_around(gray, lost))
        return followed + [d for d in searched if d.marker_id not in have]

    def _new_candidates(
        self, candidates: list[Detection], recent: list[tuple[Detection, int]]
    ) -> list[Detection]:
        """A full search's candidates that are new: wanted and not recent. Its counts of
        unknown and duplicated ids become the standing ones."""
        filtered = filter_configured(candidates, self._wanted)
        self._last_full = filtered
        known = {d.marker_id for d, _ in recent}
        return [d for d in filtered.markers if d.marker_id not in known]

    def _expected(self, det: Detection, when: int, seq: int) -> Detection:
        """Where the marker seen at frame `when` is at frame `seq`, moving as it did (each
        corner at its last velocity: turning too, to first order)."""
        before = self._before.get(det.marker_id)
        if before is None or not 0 < when - before[1] <= MOTION_FRAMES or seq <= when:
            return det
        step = (det.corners - before[0].corners) / (when - before[1])
        return Detection(det.marker_id, det.corners + step * (seq - when))

    def _search_around(self, gray: np.ndarray, recent: list[Detection]) -> list[Detection]:
        """Search the half-size frame around `recent` markers only (one mosaic), skipping
        candidates under half the smallest of their sizes."""
        regions = [
            (x0 // 2, y0 // 2, (x1 + 1) // 2, (y1 + 1) // 2)
            for x0, y0, x1, y1 in regions_around(recent, gray.shape)
        ]
        smallest = float(side_lengths(np.array([d.corners for d in recent])).min()) / 2.0
        half = self._halve_regions(gray, regions)
        return self.detector.search_mosaic(half, regions, 2.0, 0.5 * smallest)

    def _remember(self, markers: tuple[Detection, ...], seq: int) -> None:
        """Keep each marker's latest detection for the region searches."""
        for det in markers:
            last = self._recent.get(det.marker_id)
            if last is not None and last[1] < seq:
                self._before[det.marker_id] = last
            self._recent[det.marker_id] = (det, seq)
        for marker_id in [
            m for m, (_, when) in self._recent.items() if not 0 <= seq - when <= RECOVER_FRAMES
        ]:
            del self._recent[marker_id]
            self._before.pop(marker_id, None)

    def _search_full(self, gray: np.ndarray) -> list[Detection]:
        """Search the half-size frame, refine at full resolution."""
        return self.detector.refine(gray, self.detector.search(self._halve(gray), 2.0))

    def _search_half(self, gray: np.ndarray) -> list[Detection]:
        """The candidates of a search of the half-size frame, unrefined (in another thread:
        its own half-size image, and the detector's OpenCV call alone)."""
        assert self._aside_detector is not None
        return self._aside_detector.search(_halved(gray), 2.0)

    def _half_buffer(self, gray: np.ndarray) -> tuple[np.ndarray, tuple[int, int]]:
        """The reused half-size buffer for `gray` and its (width, height)."""
        h, w = gray.shape[:2]
        size = (w // 2, h // 2)
        if self._half is None or self._half.shape != (size[1], size[0]):
            self._half = np.empty((size[1], size[0]), np.uint8)
        return self._half, size

    def _halve(self, gray: np.ndarray) -> np.ndarray:
        """The half-size frame in a reused buffer."""
        return _halved(gray, self._half_buffer(gray)[0])

    def _halve_regions(
        self, gray: np.ndarray, regions: list[tuple[int, int, int, int]]
    ) -> np.ndarray:
        """The half-size buffer with only `regions` (half-size pixels) filled in: the same
        pixels `_halve` gives there (each is the mean of one aligned 2x2 block), at a fraction
        of the cost; the rest of the buffer is stale."""
        half, (width, height) = self._half_buffer(gray)
        for x0, y0, x1, y1 in regions:
            x1, y1 = min(x1, width), min(y1, height)
            if x1 > x0 and y1 > y0:
                cv2.resize(
                    gray[2 * y0 : 2 * y1, 2 * x0 : 2 * x1],
                    (x1 - x0, y1 - y0),
                    dst=half[y0:y1, x0:x1],
                    interpolation=cv2.INTER_AREA,
                )
        return half

    def _lock_step(
        self,
        gray: np.ndarray,
        model: CameraModel,
        t: float,
        seq: int,
        decode_ms: float,
        start: float,
    ) -> FrameResult:
        """While no world frame is locked: gather careful floor-marker corners."""
        step = self._lock.step(gray, self._search_full(gray), model)
        if step.world is not None and not self._refresh_requested:  # a refresh meanwhile wins
            self.world = step.world
            if step.world.outliers:
                _LOGGER.warning(
                    "camera %s: floor markers %s are not where the map has them (moved?): left"
                    " out; map the floor again",
                    self.camera.name,
                    list(step.world.outliers),
                )
        self._capture_step(gray, step.detections, model)
        filtered = filter_configured(step.detections, self._wanted)
        return FrameResult(
            frame=seq,
            t=t,
            poses=(),
            observations=_observations(filtered.markers),
            markers_seen=filtered.seen,
            ignored_ids=filtered.ignored_ids,
            duplicate_ids=filtered.duplicate_ids,
            origin_locked=self.world is not None,
            status=step.status,
            decode_ms=decode_ms,
            detect_ms=(time.perf_counter() - start) * 1e3,
            locate_ms=0.0,
            detail=step.detail,
        )

    def _empty(
        self, seq: int, t: float, status: CameraStatus, decode_ms: float, detail: str = ""
    ) -> FrameResult:
        """A result with nothing found (bad frame)."""
        return FrameResult(
            frame=seq,
            t=t,
            poses=(),
            observations=(),
            markers_seen=0,
            ignored_ids=0,
            duplicate_ids=0,
            origin_locked=self.world is not None,
            status=status,
            decode_ms=decode_ms,
            detect_ms=0.0,
            locate_ms=0.0,
            usable=False,
            detail=detail,
        )


def _halved(gray: np.ndarray, into: np.ndarray | None = None) -> np.ndarray:
    """`gray` at half size (into `into`, if given, of that size)."""
    h, w = gray.shape[:2]
    # A 2x box filter: what IMREAD_REDUCED_GRAYSCALE_2 computes, without a second decode.
    return cv2.resize(gray, (w // 2, h // 2), dst=into, interpolation=cv2.INTER_AREA)


def _sides_and_borders(
    detections: list[Detection], width: int, height: int
) -> tuple[list[float], list[float]]:
    """Each marker's mean side and its nearest corner's distance to the image border (pixels),
    all of a frame's at once: what the pose's expected error is computed from."""
    if not detections:
        return [], []
    corners = np.array([d.corners for d in detections])  # (M, 4, 2)
    low, high = corners.min(axis=1), corners.max(axis=1)
    border = np.minimum(
        np.minimum(low[:, 0], low[:, 1]),
        np.minimum(width - 1 - high[:, 0], height - 1 - high[:, 1]),
    )
    sides: list[float] = side_lengths(corners).tolist()
    borders: list[float] = border.tolist()
    return sides, borders


def _observations(markers: tuple[Detection, ...]) -> tuple[MarkerObservation, ...]:
    """Detections as the shared value type."""
    return tuple(
        MarkerObservation(d.marker_id, tuple((x, y) for x, y in d.corners.tolist()))
        for d in markers
    )
