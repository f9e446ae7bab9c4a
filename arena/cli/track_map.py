"""The floor-marker map of `arena track`: the server's saved map, or one made from the first frames.

With `[world] map_markers`, `arena track` (with SOURCE or without) places its cameras by the map
the server saved in its data dir (`floor_map.json`, as `arena serve` reuses it) when there is
one for this world frame, else by a map it makes from every camera's first MAP_FRAMES frames
(one bundle adjustment over their views, as the server's mapping does). The file is only read:
an offline run never changes what the server will use.
"""

from __future__ import annotations

import asyncio
import sys
import time
from collections.abc import AsyncIterator, Mapping
from datetime import UTC, datetime

import numpy as np

from arena.config import ArenaConfig
from arena.vision.floor_map import FloorMap, FloorMapError, build_map
from arena.vision.floor_map_file import MAP_FILE, FloorMapFileError, frame_key, load_map
from arena.vision.frames import Frame
from arena.vision.processor import FrameProcessor
from arena.vision.world import floor_marker_layout

MAP_FRAMES = 10  # frames of every camera whose floor-marker corners are averaged for the map

# One frame index: each camera's frame (decoded), or nothing once its source ended.
Group = dict[str, tuple[Frame, np.ndarray | None]]


def wants_map(config: ArenaConfig) -> bool:
    """Whether the arena has map markers (and a world frame they can be mapped in)."""
    return bool(config.world.map_markers) and config.world.frame != "camera"


def saved_map(config: ArenaConfig) -> FloorMap | None:
    """The data dir's map for this world frame (said on stderr), or None: no file, or one that
    cannot be used (why is said; the floor is then mapped from the frames)."""
    if not wants_map(config):
        return None
    path = config.server.data_dir / MAP_FILE
    if not path.exists():
        return None
    try:
        floor_map = load_map(path, config.world)
    except FloorMapFileError as err:
        _say(f"floor-marker map not used: {err}; mapping from the first frames")
        return None
    made = datetime.fromtimestamp(floor_map.created, UTC).isoformat(timespec="seconds")
    _say(
        f"floor-marker map of {_ids(floor_map)} from {path} "
        f"(made {made}, {floor_map.residual_px:.2f} px RMS)"
    )
    return floor_map


async def map_floor(
    config: ArenaConfig,
    processors: Mapping[str, FrameProcessor],
    groups: AsyncIterator[Group],
) -> FloorMap | None:
    """Map `[world] map_markers` from the first MAP_FRAMES frame indices of `groups` through
    `processors` (by camera name, each in its own thread) and place every camera by it; None
    (said on stderr) when no map results."""
    world = config.world
    captures = {name: p.start_mapping(MAP_FRAMES) for name, p in processors.items()}
    index = 0
    async for group in groups:
        await asyncio.gather(
            *(
                asyncio.to_thread(
                    processors[name].process_image,
                    frame.image if gray is None else gray,
                    frame.t,
                    frame.seq,
                )
                for name, (frame, gray) in group.items()
            )
        )
        index += 1
        if index >= MAP_FRAMES:
            break
    views = [f.result() for f in captures.values() if f.done() and not f.cancelled()]
    try:
        floor_map = build_map(
            views,
            floor_marker_layout(world),
            world.map_markers,
            float(world.map_marker_size_m or 0.0),
            frame_key(world),
            time.time(),
        )
    except FloorMapError as err:
        _say(f"no floor-marker map: {err}")
        return None
    for processor in processors.values():
        processor.set_floor_map(floor_map)
    _say(
        f"floor-marker map of {_ids(floor_map)} from {floor_map.views} views, "
        f"{floor_map.residual_px:.2f} px RMS"
    )
    return floor_map


def _ids(floor_map: FloorMap) -> str:
    return ", ".join(str(m.marker_id) for m in floor_map.markers)


def _say(message: str) -> None:
    print(f"arena track: {message}", file=sys.stderr)
