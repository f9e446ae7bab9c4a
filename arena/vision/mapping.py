"""Mapping the floor live: every camera's view over a few seconds, the adjustment off the event
loop, the map saved in the data dir and handed to every camera; one mapping at a time."""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from arena.config import ArenaConfig
from arena.tasks import start_task, stop_tasks
from arena.vision.floor_map import FloorMap, FloorMapError, MapView, build_map
from arena.vision.floor_map_file import (
    MAP_FILE,
    FloorMapFileError,
    frame_key,
    load_map,
    map_to_json,
    save_map,
)
from arena.vision.processor import FrameProcessor
from arena.vision.world import floor_marker_layout

_LOGGER = logging.getLogger(__name__)

MAP_FRAMES = 15  # frames of each camera averaged into its view (each a careful search)
MAP_TIMEOUT_S = 60.0  # no camera has given its frames by then: the mapping fails
GRACE_S = 10.0  # a camera that has not given its frames this long after the first is left out
RETRY_S = 5.0  # the first mapping (no map file) tries again this long after it failed


class MappingBusy(RuntimeError):
    """A mapping is already running."""


@dataclass(frozen=True)
class MapState:
    """What the console shows: the map (None before the first), whether one is being made, and
    why the last attempt failed."""

    floor_map: FloorMap | None
    mapping: bool
    error: str

    def to_json(self) -> dict[str, Any]:
        """For the REST route."""
        return {
            "map": None if self.floor_map is None else map_to_json(self.floor_map),
            "mapping": self.mapping,
            "error": self.error,
        }


class FloorMapper:
    """The map of `config.world.map_markers` for the cameras' processors (`processors()`)."""

    def __init__(
        self,
        config: ArenaConfig,
        processors: Callable[[], Mapping[str, FrameProcessor]],
        *,
        frames: int = MAP_FRAMES,
        timeout_s: float = MAP_TIMEOUT_S,
        grace_s: float = GRACE_S,
        retry_s: float = RETRY_S,
    ) -> None:
        """Nothing runs until start()."""
        self.config = config
        self.path: Path = config.server.data_dir / MAP_FILE
        self._processors = processors
        self._frames = frames
        self._timeout_s = timeout_s
        self._grace_s = grace_s
        self._retry_s = retry_s
        self.floor_map: FloorMap | None = None
        self.error = ""
        self._running: asyncio.Task[FloorMap | None] | None = None
        self._first: asyncio.Task[None] | None = None

    @property
    def enabled(self) -> bool:
        """Whether the arena has map markers (and a frame they can be mapped in)."""
        return bool(self.config.world.map_markers) and self.config.world.frame != "camera"

    def state(self) -> MapState:
        """The map and what is going on."""
        running = self._running is not None and not self._running.done()
        return MapState(self.floor_map, running, self.error)

    async def start(self) -> None:
        """Use the saved map, or map as soon as the cameras see the markers."""
        if not self.enabled:
            return
        try:
            self.floor_map = await asyncio.to_thread(load_map, self.path, self.config.world)
        except FloorMapFileError as err:
            if self.path.exists():
                _LOGGER.warning("floor map not used: %s", err)
            else:
                _LOGGER.info("no floor map yet (%s): mapping the floor", self.path)
            self.error = str(err) if self.path.exists() else ""
            self._first = start_task(self._map_until_done(), "floor mapping until done")
            return
        _LOGGER.info(
            "floor map %s: %d markers, %.2f px",
            self.path,
            len(self.floor_map.markers),
            self.floor_map.residual_px,
        )
        self._hand_out(self.floor_map)

    async def stop(self) -> None:
        """Cancel a mapping that is running."""
        await stop_tasks(self._first, self._running)
        self._first = self._running = None

    def request(self) -> asyncio.Task[FloorMap | None]:
        """Map again (MappingBusy while a mapping runs); the task gives the new map, or None
        when the mapping failed (why: `error`)."""
        if not self.enabled:
            raise FloorMapError("world.map_markers lists no marker")
        if self._running is not None and not self._running.done():
            raise MappingBusy("the floor is being mapped already")
        self._running = start_task(self._map(self._timeout_s), "floor mapping")
        return self._running

    async def _map_until_done(self) -> None:
        """The first mapping: it waits for the cameras' first frames however long they take,
        and is tried again until the cameras give a map."""
        while True:
            running = self._running
            if running is None or running.done():
                running = self._running = start_task(self._map(None), "first floor mapping")
            if await running is not None:
                return
            await asyncio.sleep(self._retry_s)

    async def _map(self, timeout_s: float | None) -> FloorMap | None:
        """One mapping: views of every camera, the adjustment and the file in threads."""
        world = self.config.world
        assert world.map_marker_size_m is not None
        try:
            views = await self._views(timeout_s)
            floor_map = await asyncio.to_thread(
                build_map,
                views,
                floor_marker_layout(world),
                world.map_markers,
                world.map_marker_size_m,
                frame_key(world),
                time.time(),
            )
            await asyncio.to_thread(save_map, self.path, floor_map)
        except (FloorMapError, OSError) as err:
            self.error = f"mapping failed: {err}"
            _LOGGER.warning("floor %s", self.error)
            return None
        missing = sorted(set(world.map_markers) - {m.marker_id for m in floor_map.markers})
        self.error = f"not mapped (not seen with a known marker): {missing}" if missing else ""
        _LOGGER.info(
            "floor mapped from %d views: %d markers, %.2f px RMS%s",
            floor_map.views,
            len(floor_map.markers),
            floor_map.residual_px,
            f"; {self.error}" if missing else "",
        )
        self.floor_map = floor_map
        self._hand_out(floor_map)
        return floor_map

    async def _views(self, timeout_s: float | None) -> list[MapView]:
        """Each camera's view; a camera that gives no frames in time (lost) is left out."""
        processors = dict(self._processors())
        futures = {
            name: asyncio.wrap_future(p.start_mapping(self._frames))
            for name, p in processors.items()
        }
        if not futures:
            raise FloorMapError("no camera is running")
        done, pending = await asyncio.wait(
            futures.values(), timeout=timeout_s, return_when=asyncio.FIRST_COMPLETED
        )
        if done and pending:
            # A camera lost (or stalled) is left out once the others are in.
            more, pending = await asyncio.wait(pending, timeout=self._grace_s)
            done |= more
        for future in pending:
            future.cancel()
        views = [f.result() for f in done if not f.cancelled() and f.exception() is None]
        lost = [name for name, f in futures.items() if f in pending]
        if lost:
            _LOGGER.warning("floor mapping: left out %s (no frames in time)", lost)
        views = [v for v in views if v.corners]
        if not views:
            raise FloorMapError("no camera saw a floor marker")
        return views

    def _hand_out(self, floor_map: FloorMap) -> None:
        for processor in self._processors().values():
            processor.set_floor_map(floor_map)
