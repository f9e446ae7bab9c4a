"""FrameProcessor on synthetic 1080p frames: accuracy, world lock and every kind of bad input."""

from __future__ import annotations

import csv
import json
import math
from concurrent.futures import Executor, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from arena.config import ArenaConfig, RobotConfig, load_config
from arena.config.calibration import CalibrationError
from arena.sim.overhead.occlusion import cover_marker
from arena.sim.overhead.scenario import DISTRACTOR_ID, WrittenScene, benchmark_spec, write_scene
from arena.vision.camera_model import CameraModel
from arena.vision.detect import Detection
from arena.vision.processor import FULL_SEARCH_EVERY, FrameProcessor, FrameResult, draw_overlay

FRAMES = 6


@dataclass(frozen=True)
class Scene:
    """A written scene with its config and truth, shared by the module."""

    files: WrittenScene
    config: ArenaConfig
    jpegs: list[bytes]
    truth: dict[tuple[int, str], tuple[float, float, float]]


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> Scene:
    """Six frames of the benchmark scene (10 robots, one distractor marker)."""
    files = write_scene(tmp_path_factory.mktemp("scene"), benchmark_spec(), FRAMES)
    truth = {
        (int(r["frame"]), r["robot"]): (float(r["x"]), float(r["y"]), float(r["yaw"]))
        for r in csv.DictReader(files.truth_csv.open())
    }
    jpegs = [p.read_bytes() for p in sorted(files.frames.iterdir())]
    return Scene(files, load_config(files.config), jpegs, truth)


def _processor(scene: Scene, **kwargs: object) -> FrameProcessor:
    """A processor for the scene that locks after two frames."""
    return FrameProcessor(scene.config, scene.config.cameras[0], lock_frames=2, **kwargs)


def _run(proc: FrameProcessor, scene: Scene) -> list[FrameResult]:
    """Process every frame of the scene in order."""
    return [proc.process_encoded(data, n / 30, n) for n, data in enumerate(scene.jpegs)]


def _errors(results: list[FrameResult], scene: Scene) -> np.ndarray:
    """(x, y, yaw) errors of every published pose."""
    errs = []
    for res in results:
        for p in res.poses:
            x, y, yaw = scene.truth[(res.frame, p.robot)]
            errs.append((p.pose.x - x, p.pose.y - y, math.remainder(p.pose.yaw - yaw, math.tau)))
    return np.array(errs)


def test_locks_the_world_then_locates_every_robot(scene: Scene) -> None:
    """Lock after 2 frames; then all 10 robots every frame, millimetre-accurate, no yaw steps."""
    results = _run(_processor(scene), scene)
    assert [(r.status, r.detail) for r in results[:2]] == [
        ("locking world frame", "1/2"),
        ("ok", ""),
    ]
    assert not results[0].origin_locked and results[1].origin_locked
    for res in results[2:]:
        assert res.status == "ok"
        assert sorted(p.robot for p in res.poses) == sorted(r.name for r in scene.config.robots)
        assert res.ignored_ids == 1  # the distractor on the floor
        assert DISTRACTOR_ID not in {o.marker_id for o in res.observations}
        assert res.duplicate_ids == 0
    errs = _errors(results[2:], scene)
    assert np.sqrt(np.mean(errs[:, 0] ** 2 + errs[:, 1] ** 2)) < 0.002
    assert np.degrees(np.sqrt(np.mean(errs[:, 2] ** 2))) < 0.3


def test_region_search_between_full_searches_gives_the_same_poses(scene: Scene) -> None:
    """Searching only around last frame's markers finds the same robots at the same places."""
    full = _run(_processor(scene), scene)
    regions = _run(_processor(scene, full_search_every=4), scene)
    for a, b in zip(full[2:], regions[2:], strict=True):
        pa = {p.robot: p.pose for p in a.poses}
        pb = {p.robot: p.pose for p in b.poses}
        assert pa.keys() == pb.keys()
        for name, pose in pa.items():
            assert abs(pose.x - pb[name].x) < 5e-4 and abs(pose.y - pb[name].y) < 5e-4


def test_moving_markers_are_followed_without_a_search(scene: Scene) -> None:
    """Between full searches the markers of the last frame are found again where their motion
    puts them, without the detector: once each has been seen twice (its motion known), the
    mosaic search does not run."""
    full = _run(_processor(scene), scene)
    followed = _processor(scene, full_search_every=1000)
    frame = 0
    searched: list[int] = []
    search_mosaic = followed.detector.search_mosaic

    def counted(gray, regions, scale=1.0, min_side_px=0.0):  # type: ignore[no-untyped-def]
        searched.append(frame)
        return search_mosaic(gray, regions, scale, min_side_px)

    followed.detector.search_mosaic = counted  # type: ignore[method-assign]
    results = []
    for frame, data in enumerate(scene.jpegs):
        results.append(followed.process_encoded(data, frame / 30, frame))
    # Locked at frame 1, searched whole at 2; at 3 the moving robots' motion is not known yet.
    assert searched == [3]
    for a, b in zip(full[2:], results[2:], strict=True):
        pa = {p.robot: p.pose for p in a.poses}
        pb = {p.robot: p.pose for p in b.poses}
        assert pa.keys() == pb.keys()
        for name, pose in pa.items():
            assert abs(pose.x - pb[name].x) < 5e-4 and abs(pose.y - pb[name].y) < 5e-4


def _gray(data: bytes) -> np.ndarray:
    """A JPEG's grayscale pixels."""
    return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)


def _robots(result: FrameResult) -> dict[str, tuple[float, float]]:
    """Robot name -> located (x, y)."""
    return {p.robot: (p.pose.x, p.pose.y) for p in result.poses}


def _appearing(scene: Scene) -> tuple[RobotConfig, tuple[float, float], np.ndarray, np.ndarray]:
    """The scene's last robot, where it is, the first frame with its marker covered and as is."""
    robot = scene.config.robots[-1]
    extrinsics = json.loads(scene.files.truth_json.read_text())["extrinsics"]
    x, y, _ = scene.truth[(0, robot.name)]
    model = CameraModel.load(scene.files.calibration)
    rvec, tvec = np.array(extrinsics["rvec"]), np.array(extrinsics["tvec"])
    hidden = _gray(cover_marker(scene.jpegs[0], x, y, robot.marker_height_m, model, rvec, tvec))
    return robot, (x, y), hidden, _gray(scene.jpegs[0])


def test_region_search_finds_a_new_robot_by_the_next_full_search(scene: Scene) -> None:
    """A robot whose marker was never seen (covered until now) is found within the full search
    interval, although the frames in between are searched only around known markers."""
    robot, (x, y), hidden, shown = _appearing(scene)
    assert FULL_SEARCH_EVERY > 1  # the default searches regions in between
    for appear in range(2, 2 + FULL_SEARCH_EVERY):  # the marker appears at every phase
        proc = _processor(scene)
        before = [proc.process_image(hidden, n / 30, n) for n in range(appear)]
        assert all(robot.name not in _robots(r) for r in before)
        after = [proc.process_image(shown, n / 30, n) for n in range(appear, appear + 8)]
        first = next(i for i, r in enumerate(after) if robot.name in _robots(r))
        assert first < FULL_SEARCH_EVERY
        assert all(robot.name in _robots(r) for r in after[first:])  # then kept in its region
        assert math.dist(_robots(after[-1])[robot.name], (x, y)) < 0.005


def test_region_search_finds_robots_that_jumped_in_the_next_frame(scene: Scene) -> None:
    """Every marker moves 200 px at once (out of its search region): the frame after the jump is
    searched whole, whatever the full search interval, and gives what a full search gives."""
    frame = _gray(scene.jpegs[2])
    jumped = np.roll(frame, (120, 200), axis=(0, 1))
    full = _processor(scene, full_search_every=1)
    regions = _processor(scene, full_search_every=1000)
    for proc in (full, regions):
        for n in range(6):
            proc.process_image(frame, n / 30, n)
    expected = _robots(full.process_image(jumped, 6 / 30, 6))
    assert len(expected) >= 5
    moved = _robots(regions.process_image(jumped, 6 / 30, 6))
    assert len(moved) < len(expected)  # the regions around the old places missed them
    again = _robots(regions.process_image(jumped, 7 / 30, 7))
    assert again.keys() == expected.keys()
    for name, place in expected.items():
        assert math.dist(again[name], place) < 1e-4
    # With everything found where it is now, the region search is back (and still finds it).
    assert _robots(regions.process_image(jumped, 8 / 30, 8)).keys() == expected.keys()


class _Aside(Executor):
    """Runs each submitted search in a real thread and keeps its future, so that a test can wait
    for the searches of a frame before the next (deterministic), or never let them finish."""

    def __init__(self, *, finish: bool = True, fail: int = 0) -> None:
        self._pool = ThreadPoolExecutor(1)
        self._finish = finish
        self._fail = fail  # the first searches that raise
        self.submitted: list[Future[Any]] = []

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future[Any]:
        future: Future[Any] = self._pool.submit(fn, *args, **kwargs) if self._finish else Future()
        if len(self.submitted) < self._fail:
            future = Future()
            future.set_exception(RuntimeError("a bug in the search"))
        self.submitted.append(future)
        return future

    def settle(self) -> None:
        wait(self.submitted)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._pool.shutdown(wait, cancel_futures=cancel_futures)


def _aside(scene: Scene, aside: _Aside) -> FrameProcessor:
    """A processor whose full searches run in `aside`; the worker's own detector then never
    searches a whole frame once the world is locked."""
    proc = _processor(scene)
    proc.run_full_searches_in(aside)
    return proc


def _no_whole_frame_search(proc: FrameProcessor) -> list[int]:
    """Record the worker detector's whole-frame searches (their image widths)."""
    calls: list[int] = []
    search = proc.detector.search

    def counted(gray: np.ndarray, scale: float = 1.0) -> list[Detection]:
        calls.append(gray.shape[1])
        return search(gray, scale)

    proc.detector.search = counted  # type: ignore[method-assign]
    return calls


def test_full_searches_aside_give_the_same_poses_and_find_a_new_robot(scene: Scene) -> None:
    """With the full searches aside a frame waits for no whole-frame search, its poses are those
    of the inline searches, and a robot that appears is found one frame later than inline."""
    inline = _run(_processor(scene), scene)
    robot, (x, y), hidden, shown = _appearing(scene)
    aside = _Aside()
    proc = _aside(scene, aside)
    results = []
    for n, data in enumerate(scene.jpegs):
        results.append(proc.process_encoded(data, n / 30, n))
        aside.settle()
    for a, b in zip(inline[2:], results[2:], strict=True):
        pa, pb = _robots(a), _robots(b)
        assert pa.keys() == pb.keys() and len(pa) == len(scene.config.robots)
        assert all(math.dist(pa[name], pb[name]) < 5e-4 for name in pa)
    # Locked at frame 1; frame 2, with no marker seen yet, is searched whole in the worker.
    for appear in range(3, 3 + FULL_SEARCH_EVERY):  # the marker appears at every phase
        aside = _Aside()
        proc = _aside(scene, aside)
        for n in range(appear):
            assert robot.name not in _robots(proc.process_image(hidden, n / 30, n))
            aside.settle()
        searched = _no_whole_frame_search(proc)
        after = []
        for n in range(appear, appear + 8):
            after.append(proc.process_image(shown, n / 30, n))
            aside.settle()
        assert searched == []
        first = next(i for i, r in enumerate(after) if robot.name in _robots(r))
        assert first <= FULL_SEARCH_EVERY
        assert all(robot.name in _robots(r) for r in after[first:])
        assert math.dist(_robots(after[-1])[robot.name], (x, y)) < 0.005


def test_frames_do_not_wait_for_a_full_search_aside(scene: Scene) -> None:
    """A full search that never ends (a starved thread) holds up no frame, and no second one is
    started beside it."""
    aside = _Aside(finish=False)
    proc = _aside(scene, aside)
    results = [proc.process_encoded(data, n / 30, n) for n, data in enumerate(scene.jpegs)]
    more = [proc.process_encoded(scene.jpegs[-1], 1.0 + n / 30, 10 + n) for n in range(12)]
    assert len(aside.submitted) == 1
    for res in results[2:] + more:
        assert len(res.poses) == len(scene.config.robots)


def test_a_failed_full_search_aside_is_logged_and_the_next_one_runs(
    scene: Scene, caplog: pytest.LogCaptureFixture
) -> None:
    aside = _Aside(fail=2)
    proc = _aside(scene, aside)
    results = []
    for n in range(5 * FULL_SEARCH_EVERY):
        results.append(proc.process_encoded(scene.jpegs[n % FRAMES], n / 30, n))
        aside.settle()
    assert caplog.text.count("a full search failed") == 2
    assert len(aside.submitted) >= 3
    assert all(len(r.poses) == len(scene.config.robots) for r in results[2:])


def test_duplicate_ids_are_both_ignored_with_the_full_searches_aside(scene: Scene) -> None:
    """The aside search's count of a duplicated id stands as the inline one does."""
    aside = _Aside()
    proc = _aside(scene, aside)
    for n, data in enumerate(scene.jpegs):
        proc.process_encoded(data, n / 30, n)
        aside.settle()
    image = _gray(scene.jpegs[-1])
    r1 = next(
        o
        for o in proc.process_image(image, 1.0, 99).observations
        if o.marker_id == scene.config.robots[0].marker_id
    )
    box = np.array(r1.corners)
    x0, y0 = (box.min(axis=0) - 25).astype(int)
    x1, y1 = (box.max(axis=0) + 25).astype(int)
    patch = image[y0:y1, x0:x1].copy()
    image[40 : 40 + patch.shape[0], 40 : 40 + patch.shape[1]] = patch
    results = []
    for n in range(2 * FULL_SEARCH_EVERY + 2):
        results.append(proc.process_image(image, 1.0, 100 + n))
        aside.settle()
    first = next(i for i, r in enumerate(results) if r.duplicate_ids)
    assert first <= FULL_SEARCH_EVERY
    for res in results[first:]:
        assert res.duplicate_ids == 2
        assert scene.config.robots[0].name not in {p.robot for p in res.poses}
        assert len(res.poses) == len(scene.config.robots) - 1


def test_corrupt_and_truncated_jpeg_are_reported(scene: Scene) -> None:
    """Garbage, a truncated file and an empty buffer give 'corrupt frame', never an exception."""
    proc = _processor(scene)
    data = scene.jpegs[0]
    for bad in (b"", b"\xff\xd8\xff\xe0garbage", data[: len(data) // 2], b"not a jpeg" * 100):
        res = proc.process_encoded(bad, 0.0, 7)
        assert res.status == "corrupt frame" and res.poses == () and res.frame == 7
    assert proc.process_encoded(data, 0.0, 8).status != "corrupt frame"


def test_scaled_frame_uses_scaled_intrinsics(scene: Scene) -> None:
    """A 960x540 frame (same aspect) is handled by scaling the calibration."""
    proc = _processor(scene)
    results = []
    for n, data in enumerate(scene.jpegs[:4]):
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        small = cv2.resize(image, (960, 540), interpolation=cv2.INTER_AREA)
        results.append(proc.process_image(small, n / 30, n))
    assert results[-1].status == "ok"
    errs = _errors(results, scene)
    assert len(errs) >= 10
    assert np.max(np.hypot(errs[:, 0], errs[:, 1])) < 0.006


def test_frame_of_another_aspect_ratio_names_both_sizes(scene: Scene) -> None:
    """A 1000x1000 frame cannot come from this calibration: a clear status, no poses."""
    proc = _processor(scene)
    res = proc.process_image(np.zeros((1000, 1000), np.uint8), 0.0, 0)
    assert res.status == "wrong frame size"
    assert "1000x1000" in res.detail and "1920x1080" in res.detail
    assert res.poses == ()


def test_waiting_for_the_origin_marker(scene: Scene) -> None:
    """With the origin marker covered, the status says so and no pose is published."""
    proc = _processor(scene)
    model = CameraModel.load(scene.files.calibration)
    image = cv2.imdecode(np.frombuffer(scene.jpegs[0], np.uint8), cv2.IMREAD_GRAYSCALE)
    centre = (int(model.matrix[0, 2]) + 6, int(model.matrix[1, 2]))  # marker 10 sits mid-image
    cv2.circle(image, centre, 110, 150, -1)
    for n in range(3):
        res = proc.process_image(image, n / 30, n)
        assert (res.status, res.detail) == (
            "waiting for floor markers",
            "origin marker 10 of DICT_4X4_1000",
        )
        assert not res.origin_locked and res.poses == ()
    assert proc.world is None


def test_duplicate_ids_are_both_ignored(scene: Scene) -> None:
    """A second copy of robot r1's marker in the frame drops r1 and counts both copies."""
    proc = _processor(scene)
    _run(proc, scene)
    image = cv2.imdecode(np.frombuffer(scene.jpegs[-1], np.uint8), cv2.IMREAD_GRAYSCALE)
    res = proc.process_image(image, 1.0, 99)
    r1 = next(o for o in res.observations if o.marker_id == scene.config.robots[0].marker_id)
    box = np.array(r1.corners)
    x0, y0 = (box.min(axis=0) - 25).astype(int)
    x1, y1 = (box.max(axis=0) + 25).astype(int)
    patch = image[y0:y1, x0:x1].copy()
    image[40 : 40 + patch.shape[0], 40 : 40 + patch.shape[1]] = patch
    # The copy is new: the next full search finds it; from then on r1 stays dropped, also in the
    # frames searched only around the known markers.
    results = [proc.process_image(image, 1.0, 100 + n) for n in range(2 * FULL_SEARCH_EVERY)]
    first = next(i for i, r in enumerate(results) if r.duplicate_ids)
    assert first < FULL_SEARCH_EVERY
    for res in results[first:]:
        assert res.duplicate_ids == 2
        assert scene.config.robots[0].name not in {p.robot for p in res.poses}
        assert len(res.poses) == len(scene.config.robots) - 1


def test_refresh_world_relocks(scene: Scene) -> None:
    """refresh_world drops the lock; the next good frames lock again at the same place."""
    proc = _processor(scene)
    _run(proc, scene)
    before = proc.world.camera_position
    proc.refresh_world()
    assert proc.world is None
    res = [proc.process_encoded(d, n, n) for n, d in enumerate(scene.jpegs[:2])]
    assert res[-1].origin_locked
    assert np.linalg.norm(proc.world.camera_position - before) < 0.005


def test_gray_and_colour_images_agree(scene: Scene) -> None:
    """process_image accepts BGR and grayscale and finds the same poses."""
    colour = cv2.imdecode(np.frombuffer(scene.jpegs[0], np.uint8), cv2.IMREAD_COLOR)
    gray = cv2.cvtColor(colour, cv2.COLOR_BGR2GRAY)
    a, b = _processor(scene), _processor(scene)
    for n in range(3):
        ra = a.process_image(colour, n, n)
        rb = b.process_image(gray, n, n)
    assert [p.pose for p in ra.poses] == pytest.approx([p.pose for p in rb.poses])
    floats = a.process_image(np.zeros((4, 4), np.float32), 0, 0)
    assert (floats.status, floats.detail) == ("unsupported image", "type float32")
    two = a.process_image(np.zeros((1080, 1920, 2), np.uint8), 0, 0)
    assert (two.status, two.detail) == ("unsupported image", "2 channels")
    bgra = cv2.cvtColor(colour, cv2.COLOR_BGR2BGRA)
    assert [p.pose for p in a.process_image(bgra, 9, 9).poses] == pytest.approx(
        [p.pose for p in b.process_image(gray[:, :, None], 9, 9).poses]
    )


def test_missing_calibration_is_a_clear_error(scene: Scene, tmp_path: Path) -> None:
    """No calibration, or an unreadable one, raises CalibrationError naming the problem."""
    cam = scene.config.cameras[0]
    with pytest.raises(CalibrationError, match="no calibration"):
        FrameProcessor(scene.config, replace(cam, calibration=None))
    bad = tmp_path / "calibration.yaml"
    bad.write_text("%YAML:1.0\nfoo: 1\n")
    with pytest.raises(CalibrationError, match="camera_matrix"):
        FrameProcessor(scene.config, replace(cam, calibration=bad))


def test_overlay_draws_on_an_undistorted_frame(scene: Scene) -> None:
    """The preview has the frame's size and differs from the plain undistorted frame."""
    proc = _processor(scene)
    results = _run(proc, scene)
    image = cv2.imdecode(np.frombuffer(scene.jpegs[-1], np.uint8), cv2.IMREAD_COLOR)
    out = draw_overlay(image, results[-1], proc.world, proc.camera_model)
    assert out.shape == image.shape
    plain = cv2.undistort(
        image, proc.camera_model.matrix, proc.camera_model.dist, None, proc.camera_model.matrix
    )
    assert np.count_nonzero(np.any(out != plain, axis=2)) > 5000


def test_png_frames_of_an_image_folder_are_located_like_jpegs(scene: Scene) -> None:
    """PNG bytes go through the one decoder of the live pipeline and `arena track`, like JPEGs."""
    from arena.vision.frames import Frame, decode_gray

    jpeg_proc, png_proc = _processor(scene), _processor(scene)
    for n, data in enumerate(scene.jpegs[:3]):
        decoded = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
        png = cv2.imencode(".png", decoded, [cv2.IMWRITE_PNG_COMPRESSION, 1])[1].tobytes()
        gray, _ = decode_gray(Frame(seq=n, t=n / 30, data=png))
        assert gray is not None and np.array_equal(gray, decoded)
        from_png = png_proc.process_encoded(png, n / 30, n)
        from_jpeg = jpeg_proc.process_encoded(data, n / 30, n)
    assert from_png.status == "ok" and len(from_png.poses) == len(scene.config.robots)
    assert [p.pose for p in from_png.poses] == pytest.approx([p.pose for p in from_jpeg.poses])
