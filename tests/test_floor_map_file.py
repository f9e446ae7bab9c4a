"""The floor-map file: a round trip, and every bad file refused with an error naming it."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from arena.config import CornerMarkers, WorldConfig
from arena.vision.floor_map import FloorMap, MappedMarker
from arena.vision.floor_map_file import (
    MAX_MAP_BYTES,
    FloorMapFileError,
    frame_key,
    load_map,
    map_to_json,
    save_map,
)

WORLD = WorldConfig(map_markers=(20, 21), map_marker_size_m=0.15)
MAP = FloorMap(
    frame_key(WORLD),
    (MappedMarker(20, 0.81, 0.42, 0.3, 0.15, 2), MappedMarker(21, -0.9, 0.45, -math.pi, 0.15)),
    0.083,
    2,
    1_798_000_000.0,
    (("top", 21),),
)


def test_a_saved_map_loads_as_it_was(tmp_path: Path) -> None:
    path = tmp_path / "data" / "floor_map.json"
    save_map(path, MAP)
    assert load_map(path, WORLD) == FloorMap(
        MAP.frame, MAP.markers, 0.083, 2, MAP.created, MAP.dropped
    )
    assert not list(path.parent.glob("*.partial"))


def test_markers_no_longer_configured_or_resized_are_left_out(tmp_path: Path) -> None:
    path = tmp_path / "floor_map.json"
    save_map(path, MAP)
    fewer = WorldConfig(map_markers=(21, 22), map_marker_size_m=0.15)
    assert [m.marker_id for m in load_map(path, fewer).markers] == [21]
    resized = WorldConfig(map_markers=(20, 21), map_marker_size_m=0.1)
    with pytest.raises(FloorMapFileError, match=re.escape("none of world.map_markers is in it")):
        load_map(path, resized)


def test_a_map_of_another_world_frame_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "floor_map.json"
    save_map(path, MAP)
    moved = WorldConfig(origin_marker=11, map_markers=(20, 21), map_marker_size_m=0.15)
    with pytest.raises(
        FloorMapFileError, match=re.escape("made in the world frame 'origin_marker 10 0.15'")
    ):
        load_map(path, moved)
    corners = WorldConfig(
        frame="corner_markers",
        corner_markers=CornerMarkers(bottom_left=31, bottom_right=32, top_left=9, top_right=40),
        corner_marker_size_m=0.05,
        width_m=1.6,
        height_m=0.9,
    )
    assert frame_key(corners) == "corner_markers 31,32,9,40 0.05 1.6x0.9"


def _broken(change: dict) -> dict:
    data = map_to_json(MAP)
    data.update(change)
    return data


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"{", "not JSON"),
        (b"\xff\xfe", "codec"),
        (json.dumps([1]).encode(), "is not a JSON object"),
        (json.dumps(_broken({"version": 2})).encode(), "version must be 1"),
        (json.dumps(_broken({"created": "yesterday"})).encode(), "created must be"),
        (json.dumps(_broken({"markers": []})).encode(), "markers must be a list of 1..1000"),
        (
            json.dumps(
                _broken({"markers": [{"id": 20, "x": "1", "y": 0, "yaw": 0, "size_m": 1}]})
            ).encode(),
            r"markers\[0\].x must be a number",
        ),
        (
            json.dumps(
                _broken({"markers": [{"id": 20, "x": 1e300, "y": 0, "yaw": 0, "size_m": 1}]})
            ).encode(),
            r"markers\[0\].x must be a number in -1000..1000",
        ),
        (
            b'{"version": 1, "markers": [{"x": NaN}]}',
            "frame must be",
        ),
        (
            json.dumps(_broken({"markers": [map_to_json(MAP)["markers"][0]] * 2})).encode(),
            "id 20 is listed twice",
        ),
        (json.dumps(_broken({"dropped": [["top"]]})).encode(), "dropped must be"),
        (json.dumps(_broken({"views": -1})).encode(), "views must be a count"),
    ],
)
def test_bad_files_are_refused_naming_the_file(
    tmp_path: Path, content: bytes, message: str
) -> None:
    path = tmp_path / "floor_map.json"
    path.write_bytes(content)
    with pytest.raises(FloorMapFileError, match=message) as info:
        load_map(path, WORLD)
    assert str(info.value).startswith(str(path))


def test_an_oversized_or_missing_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "floor_map.json"
    with pytest.raises(FloorMapFileError, match="No such file"):
        load_map(path, WORLD)
    path.write_bytes(b" " * (MAX_MAP_BYTES + 1))
    with pytest.raises(FloorMapFileError, match=f"at most {MAX_MAP_BYTES}"):
        load_map(path, WORLD)
