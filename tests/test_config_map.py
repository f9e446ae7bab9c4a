"""`[world] map_markers` and `map_marker_size_m`: defaults, and every clash named by its key."""

from __future__ import annotations

from pathlib import Path

import pytest

from arena.config import load_config
from tests.test_config import CORNERS, ROBOT, error_of, write


def test_map_markers_take_the_frame_markers_size_by_default(tmp_path: Path) -> None:
    config = load_config(write(tmp_path, "[world]\nmap_markers = [20, 21, 22]\n"))
    assert config.world.map_markers == (20, 21, 22)
    assert config.world.map_marker_size_m == pytest.approx(0.15)
    assert config.world.all_floor_marker_ids() == (10, 20, 21, 22)
    corners = load_config(write(tmp_path, CORNERS + "map_markers = [40]\n"))
    assert corners.world.map_marker_size_m == pytest.approx(0.046)
    sized = load_config(write(tmp_path, "[world]\nmap_markers = [20]\nmap_marker_size_m = 0.1\n"))
    assert sized.world.map_marker_size_m == pytest.approx(0.1)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[world]\nmap_markers = [20, 10]\n",
            "world.map_markers: 10 is already a marker of the world frame",
        ),
        (CORNERS + "map_markers = [32]\n", "world.map_markers: 32 is already a marker"),
        ("[world]\nmap_markers = [20, 20]\n", "world.map_markers: lists 20 more than once"),
        ("[world]\nmap_markers = [20, 5000]\n", "world.map_markers: 5000 is not a marker id"),
        ('[world]\nmap_markers = "20"\n', "world.map_markers: must be a list of marker ids"),
        ("[world]\nmap_markers = [true]\n", "world.map_markers: must be a list of marker ids"),
        (
            "[world]\nmap_markers = [20]\nmap_marker_size_m = 0\n",
            "world.map_marker_size_m",
        ),
        ('[world]\nframe = "camera"\nmap_markers = [20]\n', "world.map_markers: is not used"),
        (
            "[world]\nmap_markers = [20]\n" + ROBOT.format(name="a", marker_id=20),
            "robots[0].marker_id: 20 is already used by the map marker 20 (world.map_markers)",
        ),
    ],
)
def test_bad_map_markers_name_the_key(tmp_path: Path, text: str, message: str) -> None:
    assert message in error_of(tmp_path, text)
