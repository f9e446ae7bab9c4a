"""`arena track SOURCE` with `[world] map_markers`: the floor mapped from the source's first frames,
or the camera placed by the server's saved floor_map.json (a camera that sees no origin marker
tracks only through it); as a subprocess on rendered 1080p scenes, against the scenes' truth."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from arena.config import load_config
from arena.sim.overhead.scenario import MAP_MARKERS, mapped_spec, mapped_toml
from arena.sim.overhead.scene import SceneRenderer, SceneSpec
from arena.vision.floor_map import FloorMap, MappedMarker
from arena.vision.floor_map_file import frame_key, save_map

REPO = Path(__file__).resolve().parent.parent
MAP_IDS = tuple(m.marker_id for m in MAP_MARKERS)
FRAMES = 14
KEYS = ["frame", "t", "robot", "marker_id", "x", "y", "yaw", "source"]
pytestmark = [pytest.mark.slow, pytest.mark.timeout(300)]

# The camera turned and shifted, and a box stands on the origin marker: only map markers in view.
MOVED = replace(
    mapped_spec(),
    look_at=(0.15, -0.1),
    tilt_deg=6.0,
    roll_deg=-2.5,
    camera_height_m=2.1,
    floor_markers=MAP_MARKERS,
)


def write_frames(folder: Path, spec: SceneSpec, count: int) -> None:
    folder.mkdir(parents=True)
    renderer = SceneRenderer(spec)
    for n in range(count):
        (folder / f"{n:06d}.jpg").write_bytes(renderer.encode(renderer.render(n / 30)))


@pytest.fixture(scope="module")
def arena(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The mapped scene's frames ("frames"), the moved camera's ("moved"), its config (data dir
    "data", empty) and calibration (the same camera: the same intrinsics)."""
    root = tmp_path_factory.mktemp("trackmap")
    spec = mapped_spec()
    spec.camera_model().save(root / "calibration.yaml")
    (root / "arena.toml").write_text(mapped_toml(spec, MAP_IDS, "data"), encoding="utf-8")
    write_frames(root / "frames", spec, FRAMES)
    write_frames(root / "moved", MOVED, FRAMES)
    return root


def true_map(root: Path) -> FloorMap:
    """The map markers where the scene has them, in the file's world frame."""
    world = load_config(root / "arena.toml").world
    markers = tuple(MappedMarker(m.marker_id, m.x, m.y, m.yaw, m.size_m, 1) for m in MAP_MARKERS)
    return FloorMap(frame_key(world), markers, 0.05, 1, 1.8e9)


def track(root: Path, source: str, *args: str) -> tuple[subprocess.CompletedProcess, list[dict]]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("ARENA_")}
    out = root / "poses.jsonl"
    command = [sys.executable, "-m", "arena", "track", source, "--config", "arena.toml"]
    done = subprocess.run(
        [*command, "--out", str(out), *args],
        cwd=root,
        env={**env, "PYTHONPATH": str(REPO)},
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert done.returncode == 0, done.stderr
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert all(list(line) == KEYS for line in lines)
    return done, lines


def errors_m(lines: list[dict], spec: SceneSpec) -> list[float]:
    truth = {r.name: r.start for r in spec.robots}
    return [
        math.hypot(line["x"] - truth[line["robot"]].x, line["y"] - truth[line["robot"]].y)
        for line in lines
    ]


def test_a_source_is_mapped_from_its_first_frames_and_tracked_from_frame_0(arena: Path) -> None:
    done, lines = track(arena, "frames")
    ids = ", ".join(map(str, MAP_IDS))
    assert f"floor-marker map of {ids} from 1 views" in done.stderr
    spec = mapped_spec()
    robots = {r.name for r in spec.robots}
    assert {line["robot"] for line in lines} == robots
    for robot in robots:  # the map's frames are tracked too: from the start, every frame
        assert [line["frame"] for line in lines if line["robot"] == robot] == list(range(FRAMES))
    assert max(errors_m(lines, spec)) < 2e-3
    assert not (arena / "data" / "floor_map.json").exists()  # an offline run writes no map


def test_a_camera_without_the_origin_is_placed_by_the_saved_map(arena: Path) -> None:
    data = arena / "saved"
    save_map(data / "floor_map.json", true_map(arena))
    done, lines = track(arena, "moved", "--data-dir", str(data))
    assert f"from {data / 'floor_map.json'}" in done.stderr
    assert {line["robot"] for line in lines} == {r.name for r in MOVED.robots}
    assert max(errors_m(lines, MOVED)) < 2e-3
    # Mapping its own frames instead gives nothing: no frame marker anchors the map.
    done, lines = track(arena, "moved", "--data-dir", str(data), "--remap")
    assert "no floor-marker map" in done.stderr and lines == []
    assert "14 'waiting for floor markers: origin marker 10 of" in done.stderr


def test_a_saved_map_of_another_world_frame_is_not_used(arena: Path) -> None:
    data = arena / "other"
    save_map(data / "floor_map.json", replace(true_map(arena), frame="origin_marker 11 0.15"))
    done, lines = track(arena, "frames", "--data-dir", str(data))
    assert "floor-marker map not used" in done.stderr and "made in the world frame" in done.stderr
    assert "from 1 views" in done.stderr  # mapped from the frames instead
    assert lines and max(errors_m(lines, mapped_spec())) < 2e-3
