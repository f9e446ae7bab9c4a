"""The live camera task against the IP Webcam simulator serving synthetic scene frames."""

from __future__ import annotations

import asyncio
import contextlib
import csv
import dataclasses
import math
import socket
from pathlib import Path

import cv2
import numpy as np
import pytest

from arena.config import load_config
from arena.model.backoff import Backoff
from arena.model.types import CameraPose
from arena.sim.ipwebcam.server import IpWebcamSim
from arena.sim.overhead.scenario import benchmark_spec, write_scene
from arena.vision.pipeline import NOT_CALIBRATED_HINT, CameraStats, CameraTask
from arena.vision.sources_http import MjpegSource
from arena.vision.sources_local import VideoFileSource


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory):
    """Three standing robots around the origin marker, three frames on disk."""
    return write_scene(tmp_path_factory.mktemp("scene"), benchmark_spec(robots=3, standing=3), 3)


def _truth(scene) -> dict[str, tuple[float, float, float]]:
    with scene.truth_csv.open() as fh:
        return {
            r["robot"]: (float(r["x"]), float(r["y"]), float(r["yaw"])) for r in csv.DictReader(fh)
        }


async def _wait_for(predicate, limit_s: float) -> None:
    """Poll what the callbacks collected until `predicate` holds (or fail after limit_s)."""
    async with asyncio.timeout(limit_s):
        while not predicate():  # noqa: ASYNC110 - the callbacks have no event to wait on
            await asyncio.sleep(0.02)


def _ignore(value: object) -> None:
    """A callback for what a test does not look at."""


@contextlib.asynccontextmanager
async def _camera(scene, source=None, on_pose=_ignore, on_stats=None, interval_s: float = 0.05):
    """A started CameraTask of the scene's camera (its own source unless given); stopped after."""
    config = load_config(scene.config)
    stats: list[CameraStats] = []
    task = CameraTask(config, config.cameras[0], on_pose, on_stats or stats.append,
                      source=source, stats_interval_s=interval_s)  # fmt: skip
    await task.start()
    try:
        yield task, stats
    finally:
        await task.stop()


@contextlib.asynccontextmanager
async def _webcam(frames: list[bytes], fps: float):
    """An IP Webcam simulator serving `frames`; yields its MJPEG source."""
    sim = IpWebcamSim(frames, fps=fps)
    await sim.start()
    try:
        yield MjpegSource(sim.url + "/video")
    finally:
        await sim.stop()


@pytest.mark.slow
async def test_live_camera_publishes_poses_and_stats(scene) -> None:
    jpegs = [p.read_bytes() for p in sorted(scene.frames.iterdir())]
    poses: list[CameraPose] = []
    stats: list[CameraStats] = []
    seen_at: list[float] = []  # when each of `stats` arrived
    loop = asyncio.get_running_loop()

    def on_stats(snapshot: CameraStats) -> None:
        seen_at.append(loop.time())
        stats.append(snapshot)

    async with (
        _webcam(jpegs, fps=30.0) as source,
        _camera(scene, source, poses.append, on_stats, interval_s=0.1) as (task, _),
    ):
        await _wait_for(lambda: len({p.robot for p in poses}) == 3 and len(poses) >= 30, 15.0)
        truth = _truth(scene)
        loop_now = asyncio.get_running_loop().time()
        for pose in poses[-9:]:
            x, y, yaw = truth[pose.robot]
            assert math.hypot(pose.pose.x - x, pose.pose.y - y) < 0.01
            assert abs(math.remainder(pose.pose.yaw - yaw, math.tau)) < math.radians(1)
            assert pose.camera == "top"
            assert pose.t <= loop_now + 1e-3  # capture time on the monotonic clock
        await _wait_for(lambda: stats and stats[-1].origin_locked, 2.0)
        await _wait_for(lambda: seen_at[-1] - seen_at[0] >= 1.0, 2.0)
        last = stats[-1]
        assert last.status == "ok"
        assert last.source_status == "streaming"
        # fps is the rate frames are processed at (how fast is bench/live.py's achieved_fps):
        # the frame counter's rate over the last second or more, not more than the source's 30
        # (give or take where a frame falls at the window's edges: the simulator skips the frames
        # a stall of this test's one event loop made it miss, as a phone does, never bursts).
        since = max(i for i, t in enumerate(seen_at) if seen_at[-1] - t >= 1.0)
        counted = (last.frames - stats[since].frames) / (seen_at[-1] - seen_at[since])
        assert 0.6 * counted < last.fps < 1.6 * counted, (last.fps, counted)
        assert 0 < last.fps <= 1.15 * 30
        assert last.markers_seen >= 4  # origin marker and three robots
        assert 0 < last.latency_ms < 1000
        assert last.decode_ms > 0 and last.detect_ms > 0 and last.locate_ms > 0
        assert last.frames > 0 and last.dropped_frames >= 0 and last.bad_frames == 0
        # Refresh: the world frame is estimated again from the next frames.
        task.refresh_world()
        await _wait_for(lambda: not stats[-1].origin_locked, 3.0)
        await _wait_for(lambda: stats[-1].origin_locked, 10.0)
    leftover = [
        t.get_name() for t in asyncio.all_tasks() if t.get_name().startswith(("camera", "frames"))
    ]
    assert leftover == []


async def test_unreachable_camera_reports_offline(scene) -> None:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    source = MjpegSource(f"http://127.0.0.1:{port}/video", backoff=Backoff(0.02, 0.05))
    async with _camera(scene, source) as (_, stats):
        await _wait_for(
            lambda: stats and stats[-1].status == "offline" and stats[-1].reconnects >= 2, 3.0
        )
    assert stats[-1].frames == 0


async def test_frames_without_the_origin_marker_say_what_is_missing(scene) -> None:
    blank = cv2.imencode(".jpg", np.full((1080, 1920, 3), 128, np.uint8))[1].tobytes()
    async with _webcam([blank], fps=30.0) as source, _camera(scene, source) as (_, stats):
        await _wait_for(lambda: stats and stats[-1].frames >= 3, 5.0)
    assert (stats[-1].status, stats[-1].detail) == (
        "waiting for floor markers",
        "origin marker 10 of DICT_4X4_1000",
    )
    assert not stats[-1].origin_locked


async def test_failing_callbacks_do_not_stop_the_camera(scene, tmp_path: Path) -> None:
    jpegs = [p.read_bytes() for p in sorted(scene.frames.iterdir())]
    calls = []

    def broken(value) -> None:
        calls.append(value)
        raise RuntimeError("subscriber bug")

    async with (
        _webcam(jpegs, fps=60.0) as source,
        _camera(scene, source, on_pose=broken, on_stats=broken) as (task, _),
    ):
        await _wait_for(lambda: task.stats().frames >= 5 and len(calls) >= 5, 10.0)
    assert task.stats().errors == 0


async def test_configured_folder_source_is_replayed_and_ends(scene) -> None:
    # source = "frames", relative to the config's folder
    async with _camera(scene) as (_, stats):
        await _wait_for(lambda: stats and stats[-1].status == "ended", 5.0)
    # Replayed at 30 fps, frames the slow first (world-lock) steps could not take are dropped.
    assert stats[-1].frames + stats[-1].dropped_frames == 3
    assert stats[-1].frames >= 1
    assert not stats[-1].origin_locked


async def test_corrupt_jpegs_are_reported_not_fatal(scene) -> None:
    good = next(iter(sorted(scene.frames.iterdir()))).read_bytes()
    truncated = good[: len(good) // 3]
    async with _webcam([truncated], fps=60.0) as source, _camera(scene, source) as (_, stats):
        await _wait_for(lambda: stats and stats[-1].frames >= 5, 5.0)
    assert stats[-1].status == "corrupt frame"
    assert stats[-1].errors == 0


async def test_decoded_frames_of_the_wrong_size_name_both_sizes(scene, tmp_path: Path) -> None:
    path = tmp_path / "small.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (640, 400))
    for i in range(6):
        writer.write(np.full((400, 640, 3), 40 * i, np.uint8))
    writer.release()
    async with _camera(scene, VideoFileSource(path, realtime=True)) as (task, stats):
        await _wait_for(lambda: task.stats().status == "ended", 5.0)
    wrong = {s.detail for s in stats if s.status == "wrong frame size"}
    assert any("640x400" in d and "1920x1080" in d for d in wrong), stats[-1]


async def test_a_source_that_cannot_open_is_reported_and_stop_is_clean(
    scene, tmp_path: Path
) -> None:
    broken = tmp_path / "broken.mp4"
    broken.write_bytes(b"\x00" * 512)
    # Leaving the block stops the task, which must not raise the source's error.
    async with _camera(scene, VideoFileSource(broken, realtime=True)) as (_, stats):
        await _wait_for(lambda: stats and stats[-1].status == "source error", 3.0)
    assert "cannot open as a video file" in stats[-1].detail


async def test_a_camera_without_calibration_reports_it_and_reads_nothing(scene) -> None:
    config = load_config(scene.config)
    camera = dataclasses.replace(config.cameras[0], calibration=None)
    stats: list[CameraStats] = []
    task = CameraTask(config, camera, _ignore, stats.append, stats_interval_s=0.05)
    await task.start()
    try:
        await _wait_for(lambda: len(stats) >= 3, 3.0)
    finally:
        await task.stop()
    assert {(s.status, s.detail) for s in stats} == {("not calibrated", NOT_CALIBRATED_HINT)}
    assert task.processor is None and stats[-1].frames == 0
    leftover = [t.get_name() for t in asyncio.all_tasks() if t.get_name().startswith("camera")]
    assert leftover == []


async def test_every_processed_frame_has_its_stage_times_in_order(scene) -> None:
    """From the real IP Webcam stream: capture <= arrival <= decode start <= decoded <=
    processed <= published for each frame, CPU times measured, the frames the poses came from."""
    jpegs = [p.read_bytes() for p in sorted(scene.frames.iterdir())]
    poses: list[CameraPose] = []
    async with (
        _webcam(jpegs, fps=30.0) as source,
        _camera(scene, source, poses.append) as (task, _),
    ):
        await _wait_for(lambda: len({p.frame for p in poses}) >= 5, 30.0)
        timings = task.timings()
    assert timings and [f.seq for f in timings] == sorted({f.seq for f in timings})
    by_seq = {f.seq: f for f in timings}
    for pose in poses:
        assert by_seq[pose.frame].t == pose.t  # the simulator's X-Timestamp, its capture time
    for f in timings:
        assert f.t <= f.arrived <= f.started <= f.decoded <= f.processed <= f.published
        assert f.decode_cpu_ms > 0 and f.process_cpu_ms > 0


_STARTED_WARM = """
import asyncio, importlib.abc, sys
from pathlib import Path

class WithoutAheadOfTimeBuild(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.startswith("arena.vision._edge_kernels_"):
            raise ImportError(name)

sys.meta_path.insert(0, WithoutAheadOfTimeBuild())  # numba's JIT, as without `make setup`'s build
from arena.config import load_config
from arena.vision import edge_kernels, edges
from arena.vision.pipeline import CameraTask
from arena.vision.sources_local import ImageFolderSource

async def main():
    config = load_config(sys.argv[1])
    task = CameraTask(config, config.cameras[0], print, lambda stats: None,
                      source=ImageFolderSource(Path(sys.argv[2]), fps=30.0, realtime=True))
    await task.start()
    assert edges.KERNELS is edge_kernels
    loaded = [bool(k.signatures) for k in (edge_kernels.edge_points, edge_kernels.fit_lines)]
    await task.stop()
    print(loaded)

asyncio.run(main())
"""


def test_start_returns_with_the_edge_kernels_loaded(scene) -> None:
    """In a fresh process with numba's JIT: its kernels (and all it builds) exist when start
    returns, so the server's start-up freeze (arena.app.memory) takes them out of the
    collector's full passes."""
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-c", _STARTED_WARM, str(scene.config), str(scene.frames)],
        capture_output=True,
        text=True,
        check=True,
    )
    assert done.stdout.strip().splitlines()[-1] == "[True, True]", done.stdout + done.stderr
