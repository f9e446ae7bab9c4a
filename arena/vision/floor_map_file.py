"""The floor-marker map on disk: a small JSON file in the data dir, validated when read.

    {"version": 1, "frame": "origin_marker 10 0.15", "created": "2026-12-25T03:30:00+00:00",
     "views": 2, "residual_rms_px": 0.08, "dropped": [["top", 21]],
     "markers": [{"id": 20, "x": 0.81, "y": 0.42, "yaw": 0.3, "size_m": 0.15, "views": 2}]}

`frame` says which world frame the map was made in (frame_key): a map of another frame (the
origin marker changed, the corners moved) is refused, and so are markers of another size.
"""

from __future__ import annotations

import json
import math
import os
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from arena.config import WorldConfig
from arena.vision.floor_map import FloorMap, MappedMarker

MAP_VERSION = 1
MAP_FILE = "floor_map.json"
MAX_MAP_BYTES = 256 * 1024
MAX_MAP_MARKERS = 1000
# Coordinates beyond this (metres) are no arena's.
_MAX_COORDINATE_M = 1000.0


class FloorMapFileError(ValueError):
    """A map file that cannot be used: unreadable, not a map, or of another world frame."""


def frame_key(world: WorldConfig) -> str:
    """The world frame a map belongs to, as text: its kind, markers and their places."""
    if world.frame == "corner_markers" and world.corner_markers is not None:
        ids = ",".join(str(i) for i in world.corner_markers.ids())
        return (
            f"corner_markers {ids} {world.corner_marker_size_m:g}"
            f" {world.width_m:g}x{world.height_m:g}"
        )
    return f"{world.frame} {world.origin_marker} {world.origin_marker_size_m:g}"


def map_to_json(floor_map: FloorMap) -> dict[str, Any]:
    """The file's JSON object."""
    return {
        "version": MAP_VERSION,
        "frame": floor_map.frame,
        "created": datetime.fromtimestamp(floor_map.created, UTC).isoformat(),
        "views": floor_map.views,
        "residual_rms_px": round(floor_map.residual_px, 4),
        "dropped": [list(d) for d in floor_map.dropped],
        "markers": [
            {
                "id": m.marker_id,
                "x": m.x,
                "y": m.y,
                "yaw": m.yaw,
                "size_m": m.size_m,
                "views": m.views,
            }
            for m in floor_map.markers
        ],
    }


def save_map(path: Path, floor_map: FloorMap) -> None:
    """Write the map atomically (a reader never sees half a file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    partial.write_text(json.dumps(map_to_json(floor_map), indent=1) + "\n", encoding="utf-8")
    os.replace(partial, path)


def _number(value: object, where: str, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise FloorMapFileError(f"{where} must be a number")
    number = float(value)
    if not math.isfinite(number) or not low <= number <= high:
        raise FloorMapFileError(f"{where} must be a number in {low:g}..{high:g}")
    return number


def _count(value: object, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 1_000_000:
        raise FloorMapFileError(f"{where} must be a count (0..1000000)")
    return value


def _dropped(data: object) -> tuple[tuple[str, int], ...]:
    """The observations the adjustment left out: [[view, marker id], ...]."""
    problem = FloorMapFileError("dropped must be a list of [view, marker id]")
    if not isinstance(data, list) or len(data) > MAX_MAP_MARKERS:
        raise problem
    dropped = []
    for item in data:
        if not isinstance(item, list) or len(item) != 2 or not isinstance(item[0], str):
            raise problem
        if isinstance(item[1], bool) or not isinstance(item[1], int):
            raise problem
        dropped.append((item[0], item[1]))
    return tuple(dropped)


def _marker(item: object, where: str) -> MappedMarker:
    if not isinstance(item, dict):
        raise FloorMapFileError(f"{where} must be an object")
    marker_id = item.get("id")
    if isinstance(marker_id, bool) or not isinstance(marker_id, int) or marker_id < 0:
        raise FloorMapFileError(f"{where}.id must be a marker id")
    bound = _MAX_COORDINATE_M
    return MappedMarker(
        marker_id,
        _number(item.get("x"), f"{where}.x", -bound, bound),
        _number(item.get("y"), f"{where}.y", -bound, bound),
        _number(item.get("yaw"), f"{where}.yaw", -math.pi - 1e-9, math.pi + 1e-9),
        _number(item.get("size_m"), f"{where}.size_m", 1e-4, 10.0),
        _count(item.get("views", 1), f"{where}.views"),
    )


def map_from_json(data: object) -> FloorMap:
    """Check every field of a map file's JSON and build the map."""
    if not isinstance(data, dict):
        raise FloorMapFileError("is not a JSON object")
    if data.get("version") != MAP_VERSION:
        raise FloorMapFileError(f"version must be {MAP_VERSION}, got {data.get('version')!r}")
    frame = data.get("frame")
    if not isinstance(frame, str) or not 0 < len(frame) <= 200:
        raise FloorMapFileError("frame must be the world frame's description")
    try:
        created = datetime.fromisoformat(data.get("created")).timestamp()  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise FloorMapFileError("created must be an ISO 8601 time") from None
    items = data.get("markers")
    if not isinstance(items, list) or not 0 < len(items) <= MAX_MAP_MARKERS:
        raise FloorMapFileError(f"markers must be a list of 1..{MAX_MAP_MARKERS} markers")
    markers = [_marker(item, f"markers[{index}]") for index, item in enumerate(items)]
    ids = [m.marker_id for m in markers]
    if len(set(ids)) != len(ids):
        twice = next(i for i in ids if ids.count(i) > 1)
        raise FloorMapFileError(f"markers: id {twice} is listed twice")
    return FloorMap(
        frame,
        tuple(markers),
        _number(data.get("residual_rms_px"), "residual_rms_px", 0.0, 1e6),
        _count(data.get("views"), "views"),
        created,
        _dropped(data.get("dropped", [])),
    )


def load_map(path: Path, world: WorldConfig) -> FloorMap:
    """The map file at `path` for the world `world`: only the markers it still configures, of
    their configured size. FloorMapFileError (naming the file) when it cannot be used."""
    try:
        size = path.stat().st_size
        if size > MAX_MAP_BYTES:
            raise FloorMapFileError(f"{path}: {size} bytes, at most {MAX_MAP_BYTES}")
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise FloorMapFileError(f"{path}: {err}") from None
    try:
        floor_map = map_from_json(json.loads(text))
    except json.JSONDecodeError as err:
        raise FloorMapFileError(f"{path}: not JSON: {err}") from None
    except FloorMapFileError as err:
        raise FloorMapFileError(f"{path}: {err}") from None
    expected = frame_key(world)
    if floor_map.frame != expected:
        raise FloorMapFileError(
            f"{path}: made in the world frame {floor_map.frame!r}, not {expected!r}: map again"
        )
    size_m = world.map_marker_size_m
    wanted = set(world.map_markers)
    kept = tuple(
        m
        for m in floor_map.markers
        if m.marker_id in wanted and size_m is not None and math.isclose(m.size_m, size_m)
    )
    if not kept:
        raise FloorMapFileError(f"{path}: none of world.map_markers is in it (of that size)")
    return FloorMap(
        floor_map.frame,
        kept,
        floor_map.residual_px,
        floor_map.views,
        floor_map.created,
        floor_map.dropped,
    )
