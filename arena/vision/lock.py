"""Locking the world frame: careful marker detection over the first good frames (the floor
markers, or for the `camera` frame the robots' own markers)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from arena.config import RobotConfig, WorldConfig
from arena.vision.camera_model import CameraModel
from arena.vision.detect import Detection, MarkerDetector, filter_configured, regions_around
from arena.vision.dictionary_hint import DictionaryHint
from arena.vision.floor import FloorError, MarkerSample, fit_floor, footprint, reprojection_px
from arena.vision.floor_map import FloorMap, MapView, average_corners
from arena.vision.status import CameraStatus
from arena.vision.world import WorldEstimator, WorldFrame, missing_markers

# While floor markers are missing from the fast search, the slow careful search of the whole
# frame runs on every this-many-th frame (the first one included).
WAITING_FULL_PASS_EVERY = 10


@dataclass(frozen=True)
class LockStep:
    """What one frame of locking gave: every detection, a status and the world once locked."""

    detections: list[Detection]
    status: CameraStatus
    detail: str
    world: WorldFrame | None


class WorldLock:
    """Feeds careful (AprilTag-refined, line-fitted) floor-marker corners to a WorldEstimator."""

    def __init__(
        self,
        world: WorldConfig,
        detector: MarkerDetector,
        frames_needed: int,
        configured: frozenset[int] = frozenset(),
        floor_map: FloorMap | None = None,
    ) -> None:
        """`frames_needed` good frames are averaged into the locked world frame; `configured`:
        every marker id of the arena (the floor markers are added); `floor_map`: the mapped
        markers, which place the camera too."""
        self.config = world
        self.configured = configured | frozenset(world.all_floor_marker_ids())
        self.detector = detector
        self.estimator = WorldEstimator(world, frames_needed, floor_map)
        self._last: dict[int, Detection] = {}  # with a map: each floor marker's latest careful
        self._waiting_frames = 0
        self._hint = DictionaryHint(detector.name)

    def reset(self) -> None:
        """Start gathering again (refresh)."""
        self.estimator.reset()
        self._last.clear()
        self._waiting_frames = 0
        self._hint.reset()

    def step(self, gray: np.ndarray, coarse: list[Detection], model: CameraModel) -> LockStep:
        """Use one frame: `coarse` is the fast search's result on it."""
        layout = self.estimator.layout
        floor = [d for d in coarse if d.marker_id in layout]
        if self.estimator.missing(floor):
            # Small floor markers (the seeds' 4.6 cm corners) vanish at half size: try the fast
            # detector at full resolution first (~10 ms).
            full = self.detector.refine(gray, self.detector.search(gray))
            if not self.estimator.missing([d for d in full if d.marker_id in layout]):
                coarse = full
                floor = [d for d in coarse if d.marker_id in layout]
        if self.estimator.missing(floor):
            # Small floor markers may escape the half-size search: the slow (~300 ms) full-frame
            # pass, but only every WAITING_FULL_PASS_EVERY frames while they stay unseen.
            self._waiting_frames += 1
            if self._waiting_frames % WAITING_FULL_PASS_EVERY == 1:
                detections = self.detector.detect_careful(gray)
            else:
                detections = coarse
        elif self.estimator.any_marker and not self._last and len(floor) < len(layout):
            # With a map, a marker the half-size search missed still helps: the first good
            # frame is searched whole, carefully (~300 ms, once), the next ones around them.
            detections = self.detector.detect_careful(gray)
        else:
            # The careful pass costs ~300 ms on a whole 1080p frame; around the markers ~10 ms.
            near = list({**self._last, **{d.marker_id: d for d in floor}}.values())
            careful = self.detector.detect_careful(gray, regions_around(near, gray.shape, 0.5))
            detections = careful + [d for d in coarse if d.marker_id not in layout]
        floor = [d for d in detections if d.marker_id in layout]
        missing = self.estimator.missing(floor)
        if not missing:
            self.estimator.add(floor)
            if self.estimator.any_marker:
                self._last.update({d.marker_id: d for d in floor})
        if self.estimator.ready:
            return LockStep(detections, CameraStatus.OK, "", self.estimator.estimate(model))
        if missing:
            # The dictionary too: markers printed from another one are simply never seen.
            waiting = f"{missing_markers(self.config, missing)} of {self.detector.name}"
            waiting = _with_hint(waiting, self._hint, gray, detections, self.configured)
            return LockStep(detections, CameraStatus.WAITING_FOR_MARKERS, waiting, None)
        progress = f"{self.estimator.collected}/{self.estimator.frames_needed}"
        return LockStep(detections, CameraStatus.LOCKING, progress, None)


def _with_hint(
    detail: str,
    hint: DictionaryHint,
    gray: np.ndarray,
    seen: list[Detection],
    configured: frozenset[int],
) -> str:
    """`detail`, and while no configured marker at all is in view, which other dictionary's
    markers are (probed now and then)."""
    if any(d.marker_id in configured for d in seen):
        hint.reset()
        return detail
    found = hint.waiting(gray, len(seen))
    return f"{detail}; {found}" if found else detail


class CameraFrameLock:
    """The `camera` world frame: careful robot-marker corners of the first good frames (one or
    more robot markers seen) fitted to one floor plane (arena.vision.floor)."""

    def __init__(
        self, robots: Mapping[int, RobotConfig], detector: MarkerDetector, frames_needed: int
    ) -> None:
        """`frames_needed` frames with robot markers are fitted into the locked world frame."""
        self.robots = robots
        self.detector = detector
        self.frames_needed = max(1, frames_needed)
        self._frames: list[list[MarkerSample]] = []
        self._waiting_frames = 0
        self._hint = DictionaryHint(detector.name)

    def reset(self) -> None:
        """Start gathering again (refresh re-estimates the floor)."""
        self._frames.clear()
        self._waiting_frames = 0
        self._hint.reset()

    def _robot_markers(self, detections: list[Detection]) -> list[Detection]:
        """The configured robots' markers, each seen once."""
        return list(filter_configured(detections, frozenset(self.robots)).markers)

    def step(self, gray: np.ndarray, coarse: list[Detection], model: CameraModel) -> LockStep:
        """Use one frame: `coarse` is the fast search's result on it."""
        seen = self._robot_markers(coarse)
        if not seen:
            self._waiting_frames += 1
            if self._waiting_frames % WAITING_FULL_PASS_EVERY == 1:
                coarse = self.detector.refine(gray, self.detector.search(gray))
                seen = self._robot_markers(coarse)
        if not seen:
            ids = ", ".join(str(i) for i in sorted(self.robots))
            detail = f"robot markers {ids} of {self.detector.name} (world frame camera)"
            detail = _with_hint(detail, self._hint, gray, coarse, frozenset(self.robots))
            return LockStep(coarse, CameraStatus.WAITING_FOR_MARKERS, detail, None)
        careful = self._robot_markers(
            self.detector.detect_careful(gray, regions_around(seen, gray.shape, 0.5))
        )
        detections = careful + [d for d in coarse if d.marker_id not in self.robots]
        if careful:
            self._frames.append(
                [
                    MarkerSample(
                        d.corners,
                        self.robots[d.marker_id].marker_size_m,
                        self.robots[d.marker_id].marker_height_m,
                    )
                    for d in careful
                ]
            )
        if len(self._frames) < self.frames_needed:
            progress = f"{len(self._frames)}/{self.frames_needed}"
            return LockStep(detections, CameraStatus.LOCKING, progress, None)
        samples = [s for frame in self._frames for s in frame]
        try:
            floor, _ = fit_floor(samples, model)
            world_to_camera = floor.world_to_camera()
        except FloorError as err:
            self.reset()  # gather afresh: robots may have moved to where they agree
            return LockStep(detections, CameraStatus.WAITING_FOR_MARKERS, str(err), None)
        world = WorldFrame(
            world_to_camera,
            len(self._frames),
            reprojection_px(samples, world_to_camera, model),
            footprint(world_to_camera, model),
        )
        return LockStep(detections, CameraStatus.OK, "", world)


class MapCapture:
    """Careful corners of every floor marker (frame and map) over a few frames, for mapping."""

    def __init__(self, world: WorldConfig, detector: MarkerDetector, frames: int) -> None:
        """Gather `frames` frames."""
        self.ids = frozenset(world.all_floor_marker_ids())
        self.detector = detector
        self.frames = max(1, frames)
        self.seen = 0
        self._corners: list[dict[int, np.ndarray]] = []
        self._last: dict[int, Detection] = {}  # each floor marker's latest careful detection

    @property
    def done(self) -> bool:
        """Whether every frame asked for was seen."""
        return self.seen >= self.frames

    def step(self, gray: np.ndarray, found: list[Detection]) -> None:
        """Use one frame: `found` is what the frame's search gave. The first frame is searched
        whole, carefully (~300 ms: small and far markers the half-size search misses); the
        others around the floor markers found so far."""
        self.seen += 1
        if not self._last:
            careful = self.detector.detect_careful(gray)
        else:
            near = {d.marker_id: d for d in found if d.marker_id in self.ids}
            near = {**self._last, **near}
            regions = regions_around(near.values(), gray.shape, 0.5)
            careful = self.detector.detect_careful(gray, regions)
        once = filter_configured(careful, self.ids).markers
        self._last.update({d.marker_id: d for d in once})
        if once:
            self._corners.append({d.marker_id: d.corners for d in once})

    def view(self, name: str, model: CameraModel) -> MapView:
        """The frames' corners averaged (a frame far off a marker's median left out)."""
        corners, _ = average_corners(self._corners)
        return MapView(name, model, corners)
