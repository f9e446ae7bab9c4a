"""`arena track` without SOURCE: every configured camera from its own source, one set of tracks.

The sources are aligned by frame index (image folders sorted by name, videos frame by frame):
frame n of every camera is located (the cameras in parallel threads), then every pose of it goes
into the one tracker in capture-time order, and one line per robot is written for frame n. A
camera whose source ends leaves the others going; frames seen before every camera has locked
its world frame are held (up to the replay window) and located once they have.

With `[world] map_markers`, every camera is placed by every known floor marker it sees (a camera
that sees no frame marker by map markers alone): by the data dir's saved map, or by one made
first from the first frames of every camera (arena.cli.track_map); tracking then starts from
frame 0.
"""

from __future__ import annotations

import asyncio
from collections import Counter
from collections.abc import AsyncGenerator, AsyncIterator, Mapping
from typing import TextIO, cast

import numpy as np

from arena.cli.track_map import Group, map_floor
from arena.cli.track_run import _REPLAY_LIMIT, TrackHistory, _decoded, _frames, pose_line
from arena.config import ArenaConfig, CameraConfig
from arena.tracking import Tracker
from arena.tracking.odometry_csv import OdometryLog
from arena.vision.camera_model import CameraModel
from arena.vision.floor_map import FloorMap
from arena.vision.frames import Frame, FrameSource
from arena.vision.processor import FrameProcessor, FrameResult
from arena.vision.status import status_text

# A frame index held while cameras lock: its frames, their results, the cameras not locked then.
Held = tuple[int, Group, dict[str, FrameResult], set[str]]


class MultiCameraTracker:
    """Runs every camera's frames through its own processor into one tracker."""

    def __init__(
        self,
        config: ArenaConfig,
        cameras: Mapping[str, tuple[CameraConfig, CameraModel]],
        odometry: OdometryLog | None,
    ) -> None:
        """One processor per camera (by name), one tracker for them all."""
        self.config = config
        self.processors = {
            name: FrameProcessor(config, camera, model) for name, (camera, model) in cameras.items()
        }
        self.tracker = Tracker(config, lambda pose: None)
        self.odometry = odometry.samples if odometry else ()
        self.history = TrackHistory(odometry=self.odometry)
        self.statuses: dict[str, Counter[str]] = {name: Counter() for name in cameras}
        self.sources: Counter[str] = Counter()
        self.frames = 0
        self.preview = None  # the single-source option; not made from several cameras
        self._next_odometry = 0
        self._t0: float | None = None
        self._live: set[str] = set()

    async def run(
        self, sources: Mapping[str, FrameSource], out: TextIO, max_frames: int | None = None
    ) -> str:
        """Track until every source ended (or `max_frames` frame indices); a summary line."""
        live = {name for name, source in sources.items() if source.live}
        held: list[Held] = []
        holding = True
        index = 0
        async for group in _aligned(sources):
            if self._t0 is None:
                # Live sources stamp the monotonic clock: t counts from their first frame.
                self._t0 = min(
                    (frame.t for n, (frame, _) in group.items() if n in live), default=0.0
                )
                self._live = live
            # A frame located before its camera locked (the one completing the lock included)
            # has no poses: it is located again once the lock holds.
            unlocked = {n for n in group if self.processors[n].world is None}
            results = await self._process(group)
            if holding:
                held.append((index, group, results, unlocked))
                if self._all_locked() or len(held) > _REPLAY_LIMIT:
                    holding = False
                    await self._flush(held, out)
                    held = []
            else:
                self._consume(index, results, out)
            index += 1
            if max_frames is not None and index >= max_frames:
                break
        await self._flush(held, out)  # the sources ended before every camera locked
        return self.summary()

    async def _flush(self, held: list[Held], out: TextIO) -> None:
        """Write the held frame indices in order, locating again the frames of every camera
        that was not locked then and is now."""
        for index, group, results, unlocked in held:
            again = {
                n: item
                for n, item in group.items()
                if n in unlocked and self.processors[n].world is not None
            }
            redone = await self._process(again)
            self._consume(index, {**results, **redone}, out)

    async def map_floor(self, sources: Mapping[str, FrameSource]) -> FloorMap | None:
        """Map `[world] map_markers` from the sources' first frames and place every camera by
        the map (arena.cli.track_map); None when no map results."""
        return await map_floor(self.config, self.processors, _aligned(sources))

    def _all_locked(self) -> bool:
        return all(p.world is not None for p in self.processors.values())

    async def _process(self, group: Group) -> dict[str, FrameResult]:
        """Every camera's frame of one index, located in parallel threads."""
        names = list(group)
        results = await asyncio.gather(
            *(asyncio.to_thread(self._locate, name, *group[name]) for name in names)
        )
        return dict(zip(names, results, strict=True))

    def _locate(self, name: str, frame: Frame, gray: np.ndarray | None) -> FrameResult:
        """One camera's frame (worker thread); undecodable bytes are reported corrupt."""
        image = frame.image if gray is None else gray
        t = frame.t - (self._t0 or 0.0) if name in self._live else frame.t
        return self.processors[name].process_image(image, t, frame.seq)

    def _consume(self, index: int, results: Mapping[str, FrameResult], out: TextIO) -> None:
        """Fuse one frame index (odometry up to its time, then the poses by capture time)."""
        t = max(r.t for r in results.values())
        while (
            self._next_odometry < len(self.odometry) and self.odometry[self._next_odometry].t <= t
        ):
            self.tracker.add_odometry(self.odometry[self._next_odometry])
            self._next_odometry += 1
        self.frames += 1
        for name, result in results.items():
            self.statuses[name][status_text(result.status, result.detail)] += 1
        poses = sorted((p for r in results.values() for p in r.poses), key=lambda p: p.t)
        for measured in poses:
            self.tracker.add_camera_pose(measured)
            p = measured.pose
            self.history.camera[measured.robot].append((measured.t, p.x, p.y, p.yaw))
        self.tracker.tick(t)
        for robot in self.tracker.robots():
            pose = self.tracker.pose_at(robot, t)
            if pose is None:
                continue
            out.write(pose_line(index, pose) + "\n")
            self.sources[pose.source.value] += 1
            self.history.published[robot].append(pose)

    def summary(self) -> str:
        """Frames, poses by source, each camera's frame statuses, what the tracker refused."""
        sources = ", ".join(f"{n} {s}" for s, n in sorted(self.sources.items())) or "none"
        cameras = "; ".join(
            f"{name}: " + (", ".join(f"{n} {s!r}" for s, n in counts.most_common()) or "none")
            for name, counts in self.statuses.items()
        )
        verdicts = self.tracker.stats.verdicts
        refused = verdicts.get("rejected", 0) + verdicts.get("too_old", 0)
        return (
            f"track: {self.frames} frames of {len(self.processors)} cameras ({cameras}); "
            f"poses written: {sources}; camera poses refused by the gate: {refused}"
        )


async def _aligned(sources: Mapping[str, FrameSource]) -> AsyncIterator[Group]:
    """Frame n of every source that still has one, until all ended."""
    # _decoded is an async generator (it closes its source on aclose).
    streams = {
        name: cast(AsyncGenerator[tuple[Frame, np.ndarray | None], None], _decoded(_frames(source)))
        for name, source in sources.items()
    }
    try:
        while streams:
            names = list(streams)
            items = await asyncio.gather(*(anext(streams[n], None) for n in names))
            group: Group = {}
            for name, item in zip(names, items, strict=True):
                if item is None:
                    await streams.pop(name).aclose()
                else:
                    group[name] = item
            if group:
                yield group
    finally:
        for stream in streams.values():
            await stream.aclose()
