"""The floor-marker map on rendered 1080p scenes (distortion, noise, uneven light, JPEG): mapped
from a camera's frames, then the faults: the camera moved (placed again by the map, the origin
out of its view), a map marker moved (left out, and mapping again puts it right), one covered,
and a camera lost while mapping."""

from __future__ import annotations

import math
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from arena.config import ArenaConfig, load_config
from arena.sim.overhead.scenario import MAP_MARKERS, mapped_spec, mapped_toml
from arena.sim.overhead.scene import FloorMarker, SceneRenderer, SceneSpec
from arena.vision.floor_map import FloorMap, build_map
from arena.vision.floor_map_file import frame_key, load_map
from arena.vision.mapping import FloorMapper
from arena.vision.processor import FrameProcessor, FrameResult
from arena.vision.world import floor_marker_layout
from tests.polling import eventually

MAP_IDS = tuple(m.marker_id for m in MAP_MARKERS)
pytestmark = pytest.mark.slow


def frames_of(spec: SceneSpec, count: int) -> list[bytes]:
    renderer = SceneRenderer(spec)
    return [renderer.encode(renderer.render(n / 30)) for n in range(count)]


@pytest.fixture(scope="module")
def frames() -> list[bytes]:
    return frames_of(mapped_spec(), 12)


def config_for(tmp_path: Path, spec: SceneSpec) -> ArenaConfig:
    spec.camera_model().save(tmp_path / "calibration.yaml")
    (tmp_path / "frames").mkdir(exist_ok=True)
    path = tmp_path / "arena.toml"
    path.write_text(mapped_toml(spec, MAP_IDS, str(tmp_path / "data")), encoding="utf-8")
    return load_config(path)


def processor(config: ArenaConfig, floor_map: FloorMap | None = None) -> FrameProcessor:
    return FrameProcessor(config, config.cameras[0], lock_frames=3, floor_map=floor_map)


def run(proc: FrameProcessor, frames: list[bytes]) -> list[FrameResult]:
    return [proc.process_encoded(data, n / 30, n) for n, data in enumerate(frames)]


def map_of(config: ArenaConfig, proc: FrameProcessor, frames: list[bytes]) -> FloorMap:
    future = proc.start_mapping(len(frames))
    run(proc, frames)
    world = config.world
    assert world.map_marker_size_m is not None
    return build_map(
        [future.result(timeout=0)],
        floor_marker_layout(world),
        world.map_markers,
        world.map_marker_size_m,
        frame_key(world),
        0.0,
    )


def locked_by_map(tmp_path: Path, spec: SceneSpec, frames: list[bytes]) -> FrameProcessor:
    """A processor that mapped the floor from `frames`, then locked its world frame by that map."""
    config = config_for(tmp_path, spec)
    proc = processor(config, map_of(config, processor(config), frames))
    run(proc, frames)
    return proc


def map_error_m(floor_map: FloorMap, truth: tuple[FloorMarker, ...]) -> dict[int, float]:
    errors = {}
    for marker in truth:
        mapped = floor_map.marker(marker.marker_id)
        assert mapped is not None, marker
        errors[marker.marker_id] = math.hypot(mapped.x - marker.x, mapped.y - marker.y)
        assert abs(math.remainder(mapped.yaw - marker.yaw, math.tau)) < math.radians(0.2)
    return errors


def robot_rmse_m(results: list[FrameResult], spec: SceneSpec) -> float:
    truth = {r.name: r.start for r in spec.robots}
    errors = [
        math.hypot(p.pose.x - truth[p.robot].x, p.pose.y - truth[p.robot].y)
        for result in results
        for p in result.poses
    ]
    assert errors
    return float(np.sqrt(np.mean(np.square(errors))))


def test_a_camera_maps_the_floor_and_is_placed_by_every_marker(
    tmp_path: Path, frames: list[bytes]
) -> None:
    spec = mapped_spec()
    config = config_for(tmp_path, spec)
    proc = processor(config)
    floor_map = map_of(config, proc, frames)
    assert max(map_error_m(floor_map, MAP_MARKERS).values()) < 2e-3
    assert proc.world is not None and proc.world.markers == (10,)  # locked by the origin alone
    proc.set_floor_map(floor_map)
    results = run(proc, frames)
    assert proc.world is not None and proc.world.markers == (10, *MAP_IDS)
    assert proc.world.outliers == ()
    assert robot_rmse_m([r for r in results if r.poses], spec) < 1e-3


def test_a_moved_camera_is_placed_by_the_map_alone(tmp_path: Path, frames: list[bytes]) -> None:
    """The camera turned and shifted, and a box stands on the origin marker: the map markers
    it still sees place it."""
    spec = mapped_spec()
    config = config_for(tmp_path, spec)
    floor_map = map_of(config, processor(config), frames)
    moved = replace(spec, look_at=(0.15, -0.1), tilt_deg=6.0, roll_deg=-2.5, camera_height_m=2.1)
    moved = replace(moved, floor_markers=MAP_MARKERS)
    proc = processor(config, floor_map)
    results = run(proc, frames_of(moved, 6))
    assert proc.world is not None and len(proc.world.markers) >= 3
    assert set(proc.world.markers) <= set(MAP_IDS)
    truth = moved.world_to_camera().inverse().translation
    assert np.linalg.norm(proc.world.camera_position - truth) < 5e-3
    assert robot_rmse_m([r for r in results if r.poses], moved) < 1e-3
    # Without the map it waits for the origin marker.
    alone = processor(config)
    [*_, last] = run(alone, frames_of(moved, 2))
    assert alone.world is None and "origin marker 10" in last.detail


def test_a_locked_camera_that_moves_is_placed_again_by_itself(
    tmp_path: Path, frames: list[bytes]
) -> None:
    """Locked by the origin and the map, then turned and shifted (the origin now covered): it
    notices that no marker is where its extrinsics put them and locks again by the map."""
    spec = mapped_spec()
    proc = locked_by_map(tmp_path, spec, frames)
    locked = proc.world
    assert locked is not None and locked.markers == (10, *MAP_IDS)
    moved = replace(spec, look_at=(0.15, -0.1), tilt_deg=6.0, roll_deg=-2.5, camera_height_m=2.1)
    moved = replace(moved, floor_markers=MAP_MARKERS)
    moved_frames = frames_of(moved, 6)
    results = [
        proc.process_encoded(moved_frames[n % 6], (100 + n) / 30, 100 + n) for n in range(60)
    ]
    assert proc.world is not None and proc.world is not locked
    assert set(proc.world.markers) <= set(MAP_IDS) and len(proc.world.markers) >= 3
    truth = moved.world_to_camera().inverse().translation
    assert np.linalg.norm(proc.world.camera_position - truth) < 5e-3
    relocked = next(n for n, r in enumerate(results) if not r.origin_locked)
    assert robot_rmse_m([r for r in results[relocked:] if r.poses], moved) < 1e-3


def test_a_moved_map_marker_does_not_move_the_camera(tmp_path: Path, frames: list[bytes]) -> None:
    """One marker off its place while the others stay: the camera keeps its lock."""
    spec = mapped_spec()
    proc = locked_by_map(tmp_path, spec, frames)
    locked = proc.world
    kicked = list(MAP_MARKERS)
    kicked[2] = replace(kicked[2], x=kicked[2].x - 0.04, yaw=kicked[2].yaw + 0.2)
    now = frames_of(replace(spec, floor_markers=(spec.floor_markers[0], *kicked)), 6)
    results = [proc.process_encoded(now[n % 6], (100 + n) / 30, 100 + n) for n in range(40)]
    assert proc.world is locked and all(r.origin_locked for r in results)


def test_a_moved_map_marker_is_left_out_and_mapping_again_puts_it_right(
    tmp_path: Path, frames: list[bytes]
) -> None:
    spec = mapped_spec()
    config = config_for(tmp_path, spec)
    floor_map = map_of(config, processor(config), frames)
    kicked = list(MAP_MARKERS)
    kicked[2] = replace(kicked[2], x=kicked[2].x - 0.04, yaw=kicked[2].yaw + 0.2)
    now = replace(spec, floor_markers=(spec.floor_markers[0], *kicked))
    now_frames = frames_of(now, 8)
    proc = processor(config, floor_map)
    results = run(proc, now_frames)
    assert proc.world is not None and proc.world.outliers == (42,)
    assert 42 not in proc.world.markers
    assert robot_rmse_m([r for r in results if r.poses], now) < 1e-3
    again = map_of(config, processor(config), now_frames)
    assert max(map_error_m(again, tuple(kicked)).values()) < 2e-3


def test_a_covered_map_marker_leaves_the_others(tmp_path: Path, frames: list[bytes]) -> None:
    spec = mapped_spec()
    config = config_for(tmp_path, spec)
    floor_map = map_of(config, processor(config), frames)
    covered = replace(spec, floor_markers=tuple(m for m in spec.floor_markers if m.marker_id != 41))
    proc = processor(config, floor_map)
    results = run(proc, frames_of(covered, 6))
    assert proc.world is not None and proc.world.markers == (10, 40, 42, 43)
    assert robot_rmse_m([r for r in results if r.poses], covered) < 1e-3


async def test_a_camera_lost_while_mapping_is_left_out(tmp_path: Path, frames: list[bytes]) -> None:
    """Two cameras; one never gives a frame: the map comes from the other, saved, reused."""
    spec = mapped_spec()
    config = config_for(tmp_path, spec)
    live, lost = processor(config), processor(config)
    mapper = FloorMapper(config, lambda: {"top": live, "lost": lost}, frames=8, grace_s=0.2)
    stop = threading.Event()

    def feed() -> None:  # the live camera's worker thread
        n = 0
        while not stop.is_set():
            live.process_encoded(frames[n % len(frames)], n / 30, n)
            n += 1

    worker = threading.Thread(target=feed)
    worker.start()
    try:
        await mapper.start()  # no map file: the first mapping starts
        first = await eventually(lambda: mapper.floor_map, timeout_s=300)
    finally:
        stop.set()
        worker.join()
        await mapper.stop()
    assert first.views == 1 and {m.marker_id for m in first.markers} == set(MAP_IDS)
    saved = load_map(mapper.path, config.world)
    assert saved.markers == first.markers and saved.created == pytest.approx(first.created)
    reused = processor(config)
    again = FloorMapper(config, lambda: {"top": reused})
    await again.start()  # the next start reuses the file
    assert again.floor_map is not None and again.floor_map.markers == first.markers
    assert not again.state().mapping
    run(reused, frames[:4])
    assert reused.world is not None and reused.world.markers == (10, *MAP_IDS)
