"""Two overhead cameras over one arena: one track per robot, fused in the overlap, a camera lost.

Offline: `arena track` without SOURCE on two rendered folders (a robot crossing the overlap, a
camera whose frames end half way). Live: the real app with two IP Webcam simulators, `/state`'s
per-camera statistics and floor outlines, one camera stopped mid-run, and the operator console.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import re
import subprocess
import sys
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import socketio
from aiohttp.test_utils import TestServer

from arena.app import build_app
from arena.app.keys import BUS
from arena.bus import CAMERA_POSES
from arena.config import load_config
from arena.model.types import CameraPose, Pose2D
from arena.sim.ipwebcam.server import IpWebcamSim
from arena.sim.overhead.multi import (
    OverheadCamera,
    multi_camera_toml,
    side_by_side,
    write_multi_camera,
)
from arena.sim.overhead.scene import DriveSegment, FloorMarker, SceneRenderer, ScriptedRobot
from arena.sim.ports import free_port_block
from arena.vision.floor_map import FloorMap, MappedMarker
from arena.vision.floor_map_file import frame_key, save_map
from tests.config_kit import loopback_gateway, tables_of, write_config
from tests.operator_kit import PASSWORD, sign_in_console
from tests.polling import eventually

REPO = Path(__file__).resolve().parent.parent
FRAMES = 90
ORIGIN = (FloorMarker(10, 0.0, 0.0, 0.15),)  # in the overlap: both cameras lock on it


def _robots() -> tuple[ScriptedRobot, ...]:
    """r1 crosses the overlap (x -0.6 -> 0.6 at 0.4 m/s), r2 stands where only `right` sees it."""
    return (
        ScriptedRobot("r1", 11, Pose2D(-0.6, 0.3, 0.0), (DriveSegment(3.0, 0.4, 0.0),)),
        ScriptedRobot("r2", 12, Pose2D(1.2, -0.3, 2.0)),
    )


@pytest.fixture(scope="module")
def arena_folders(tmp_path_factory: pytest.TempPathFactory):
    """Two cameras' frames, 3 s at 30 fps, and a copy of the config whose `right` camera's
    frames end after 1.5 s."""
    root = tmp_path_factory.mktemp("multicam")
    written = write_multi_camera(root, side_by_side(_robots(), ORIGIN), FRAMES)
    short = root / "right-short"
    short.mkdir()
    for path in sorted(written.frames["right"].iterdir())[: FRAMES // 2]:
        (short / path.name).symlink_to(path)
    text = written.config.read_text().replace('source = "right"', 'source = "right-short"')
    (root / "lost.toml").write_text(text)
    return written


def _track(root: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run(
        [sys.executable, "-m", "arena", "track", *args],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def _truth(written) -> dict[tuple[int, str], dict[str, str]]:
    with written.truth_csv.open() as fh:
        return {(int(r["frame"]), r["robot"]): r for r in csv.DictReader(fh)}


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


@pytest.mark.slow
@pytest.mark.timeout(300)  # 58 s alone at load 31: two renders and an arena track
def test_track_without_source_follows_a_robot_across_the_overlap(arena_folders, tmp_path) -> None:
    out = tmp_path / "poses.jsonl"
    done = _track(arena_folders.root, "--config", "arena.toml", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert f"{FRAMES} frames of 2 cameras" in done.stderr
    lines = _lines(out)
    truth = _truth(arena_folders)
    keys = ["frame", "t", "robot", "marker_id", "x", "y", "yaw", "source"]
    assert all(list(line) == keys for line in lines)
    by_robot: dict[str, list[dict]] = {}
    for line in lines:
        by_robot.setdefault(line["robot"], []).append(line)
    # One line per robot per frame (r1 is always seen by one camera or both).
    assert [line["frame"] for line in by_robot["r1"]] == list(range(FRAMES))
    assert [line["frame"] for line in by_robot["r2"]] == list(range(FRAMES))
    seen_by = {truth[(n, "r1")]["seen_by"] for n in range(FRAMES)}
    assert seen_by == {"left", "left right", "right"}  # it really crossed
    errors, steps = [], []
    previous = None
    for line in by_robot["r1"]:
        row = truth[(line["frame"], "r1")]
        errors.append(math.hypot(line["x"] - float(row["x"]), line["y"] - float(row["y"])))
        if previous is not None:
            # How much the track's step differs from the true step: a handover jump shows here.
            true_step = float(row["x"]) - float(truth[(previous["frame"], "r1")]["x"])
            steps.append(abs(line["x"] - previous["x"] - true_step))
        previous = line
    assert max(errors) < 2e-3, max(errors)
    assert max(steps) < 1e-3, max(steps)


@pytest.mark.slow
def test_track_without_source_fuses_odometry_and_outlives_a_camera_that_ends(
    arena_folders, tmp_path
) -> None:
    out = tmp_path / "poses.jsonl"
    odometry = str(arena_folders.odometry_csv)
    done = _track(
        arena_folders.root, "--config", "lost.toml", "--odometry", odometry, "--out", str(out)
    )
    assert done.returncode == 0, done.stderr
    assert f"right: {FRAMES // 2} 'ok'" in done.stderr
    lines = _lines(out)
    truth = _truth(arena_folders)
    r1 = [line for line in lines if line["robot"] == "r1"]
    r2 = [line for line in lines if line["robot"] == "r2"]
    assert [line["frame"] for line in r1] == list(range(FRAMES))
    # Seen by `left` until x ~ 0.45 m (frame ~80), then by nobody: odometry carries it on.
    assert {line["source"] for line in r1 if line["frame"] < 75} == {"fused"}
    assert {line["source"] for line in r1 if line["frame"] > 86} == {"odometry"}
    # r2 stands where only `right` sees it: once right's frames end, odometry alone carries it.
    assert {line["source"] for line in r2 if line["frame"] < FRAMES // 2} == {"fused"}
    assert {line["source"] for line in r2 if line["frame"] > FRAMES // 2} <= {"odometry"}
    for line in r1:
        row = truth[(line["frame"], "r1")]
        error = math.hypot(line["x"] - float(row["x"]), line["y"] - float(row["y"]))
        assert error < (2e-3 if line["source"] == "fused" else 10e-3), line


def test_track_without_source_needs_a_calibrated_camera(tmp_path) -> None:
    (tmp_path / "arena.toml").write_text('[[cameras]]\nname = "top"\nsource = "frames"\n')
    done = _track(tmp_path, "--config", "arena.toml", "--out", "poses.jsonl")
    assert done.returncode == 2
    assert "camera 'top' has no calibration" in done.stderr
    done = _track(tmp_path, "--config", "arena.toml", "--camera", "nope", "--out", "poses.jsonl")
    assert done.returncode == 2 and "has no camera 'nope'" in done.stderr


# ----- live: the real app with two IP Webcam cameras ----------------------------------------------

# Standing: r1 in the overlap, r2 where only `left` sees it, r3 where only `right` does.
STANDING = (
    ScriptedRobot("r1", 11, Pose2D(0.05, 0.35, 0.4)),
    ScriptedRobot("r2", 12, Pose2D(-1.2, -0.3, 2.0)),
    ScriptedRobot("r3", 13, Pose2D(1.2, 0.3, -1.0)),
)


@dataclass
class TwoCameras:
    """The running app, its two cameras and what the test reads."""

    server: TestServer
    sims: dict[str, IpWebcamSim]
    cameras: tuple[OverheadCamera, ...]
    camera_poses: list[CameraPose]

    def url(self, path: str) -> str:
        return f"http://{self.server.host}:{self.server.port}{path}"


@contextlib.asynccontextmanager
async def two_cameras(tmp_path: Path, database_url: str) -> AsyncIterator[TwoCameras]:
    """The app with `left` and `right` IP Webcam simulators serving their view of STANDING."""
    cameras = side_by_side(STANDING, ORIGIN)
    sims = {}
    async with contextlib.AsyncExitStack() as stack:
        for camera in cameras:
            renderer = SceneRenderer(camera.spec)
            renderer.model.save(tmp_path / f"{camera.name}.yaml")
            sim = IpWebcamSim([renderer.encode(renderer.render(0.0))], fps=10)
            sims[camera.name] = await stack.enter_async_context(sim)
        text = multi_camera_toml(
            cameras,
            {name: f"{sim.url}/video" for name, sim in sims.items()},
            {c.name: f"{c.name}.yaml" for c in cameras},
        )
        write_config(
            tmp_path / "arena.toml",
            tables_of(text),
            {
                "server": {"data_dir": "data"},
                "gateway": loopback_gateway(4),
                "operator": {"password": PASSWORD},
            },
        )
        app = build_app(load_config(tmp_path / "arena.toml"), database_url=database_url)
        server = TestServer(app, host="127.0.0.1")
        await server.start_server()
        stack.push_async_callback(server.close)
        poses: list[CameraPose] = []
        stack.callback(app[BUS].subscribe(CAMERA_POSES, poses.append))
        yield TwoCameras(server, sims, cameras, poses)


class StateClient:
    """A `/state` client keeping the newest pose per robot and stats per camera."""

    def __init__(self) -> None:
        self.client = socketio.AsyncClient(reconnection=False)
        self.poses: dict[str, dict[str, Any]] = {}
        self.cameras: dict[str, dict[str, Any]] = {}
        self.client.on("snapshot", self._take, namespace="/state")
        self.client.on("diff", self._take, namespace="/state")

    def _take(self, message: dict[str, Any]) -> None:
        for pose in message.get("poses") or []:
            self.poses[pose["robot"]] = pose
        for stats in message.get("camera_stats") or []:
            self.cameras[stats["camera"]] = stats


def _inside(point: tuple[float, float], polygon: list[list[float]]) -> bool:
    """Even-odd rule."""
    x, y = point
    inside = False
    for (x0, y0), (x1, y1) in zip(polygon, polygon[1:] + polygon[:1], strict=True):
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def _near(pose: dict[str, Any], robot: ScriptedRobot, tolerance_m: float = 2e-3) -> bool:
    truth = robot.pose(0.0)
    return math.hypot(pose["pose"]["x"] - truth.x, pose["pose"]["y"] - truth.y) < tolerance_m


async def test_two_live_cameras_track_each_robot_once_and_one_lost_leaves_the_other(
    tmp_path: Path, pg_database: str
) -> None:
    async with two_cameras(tmp_path, pg_database) as arena:
        state = StateClient()
        await state.client.connect(arena.url("/"), namespaces=["/state"], transports=["websocket"])
        try:
            await eventually(
                lambda: state.cameras,
                60.0,
                until=lambda c: len(c) == 2 and all(s["status"] == "ok" for s in c.values()),
            )
            await eventually(lambda: state.poses, 30.0, until=lambda p: len(p) == 3)
            for robot in STANDING:
                assert _near(state.poses[robot.name], robot), state.poses[robot.name]
            # r1 stands in the overlap: both cameras measure it, one track holds it.
            await eventually(
                lambda: {p.camera for p in arena.camera_poses if p.robot == "r1"},
                30.0,
                until=lambda cams: cams == {"left", "right"},
            )
            assert {p.camera for p in arena.camera_poses if p.robot == "r2"} == {"left"}
            assert {p.camera for p in arena.camera_poses if p.robot == "r3"} == {"right"}
            # Both see the origin marker in the overlap: it alone placed each, its corners agree.
            for stats in state.cameras.values():
                placement = stats["placement"]
                assert placement["markers"] == [10] and placement["left_out"] == []
                assert placement["map_markers"] == [] and 0 < placement["reprojection_px"] < 1
            # Each camera's floor outline, from its locked extrinsics, holds what it sees.
            views = {name: s["view_m"] for name, s in state.cameras.items()}
            for name, robots in (("left", ("r1", "r2")), ("right", ("r1", "r3"))):
                for robot in STANDING:
                    truth = robot.pose(0.0)
                    assert _inside((truth.x, truth.y), views[name]) == (robot.name in robots)

            await arena.sims["right"].stop()  # the right camera is lost
            await eventually(
                lambda: state.cameras["right"]["status"], 30.0, until=lambda s: s != "ok"
            )
            assert state.cameras["right"]["status"] in ("offline", "connecting", "stalled")
            seen = len(arena.camera_poses)
            # The left camera keeps tracking r1 (and r2), alone now, where it was.
            await eventually(
                lambda: arena.camera_poses[seen:],
                30.0,
                until=lambda new: {p.robot for p in new if p.camera == "left"} >= {"r1", "r2"},
            )
            first_t = state.poses["r1"]["t"]
            await eventually(lambda: state.poses["r1"]["t"], 30.0, until=lambda t: t > first_t)
            assert _near(state.poses["r1"], STANDING[0])
            assert not state.poses["r1"].get("stale")
            assert state.cameras["left"]["status"] == "ok"
            assert all(p.camera == "left" for p in arena.camera_poses[seen + 2 :])
            # r3 was seen by the right camera only: its track goes stale.
            await eventually(lambda: state.poses["r3"], 30.0, until=lambda p: p.get("stale"))
        finally:
            await state.client.disconnect()


@pytest.mark.browser
async def test_the_console_shows_every_camera_and_its_floor_on_the_map(
    browser_page, tmp_path: Path, pg_database: str
) -> None:
    async with two_cameras(tmp_path, pg_database) as arena:
        page = browser_page
        await sign_in_console(page, arena.url("/operator"))
        tiles = "#camera-tiles figure"
        await page.wait_for_function(
            f"[...document.querySelectorAll('{tiles}')].length === 2 && "
            f"[...document.querySelectorAll('{tiles}')].every((f) => "
            "f.dataset.status === 'ok' && f.querySelector('img').naturalWidth > 0)",
            timeout=60_000,
        )
        captions = await page.locator(f"{tiles} figcaption").all_text_contents()
        assert captions == ["left: ok", "right: ok"]
        await page.wait_for_function("document.querySelectorAll('#cameras tbody tr').length === 2")
        # Which markers placed each camera, and how well they agree (the origin alone here).
        placed = await page.locator("#cameras tbody td:nth-child(8)").all_text_contents()
        assert len(placed) == 2, placed
        assert all(re.fullmatch(r"origin 10 · 0\.\d\d px", p) for p in placed), placed
        await page.screenshot(path=str(tmp_path / "console-two-cameras.png"), full_page=True)
        await arena.sims["right"].stop()
        await page.wait_for_function(
            f"document.querySelector('{tiles}[data-camera=right]').dataset.status !== 'ok'",
            timeout=30_000,
        )
        caption = await page.locator(f"{tiles}[data-camera=right] figcaption").text_content()
        assert caption is not None and not caption.endswith(": ok")
        await page.screenshot(path=str(tmp_path / "console-camera-lost.png"), full_page=True)


@pytest.mark.slow
@pytest.mark.timeout(300)  # 58 s alone at load 31: two renders and an arena track
def test_a_camera_that_sees_no_origin_is_placed_by_the_map_markers(tmp_path) -> None:
    # The origin where only `left` sees it; map markers over the floor, two in the overlap.
    origin = FloorMarker(10, -1.1, 0.0, 0.15)
    mapped = (
        FloorMarker(20, -0.25, 0.45, 0.15),
        FloorMarker(21, 0.25, -0.45, 0.15),
        FloorMarker(22, 1.15, 0.45, 0.15),
    )
    standing = (ScriptedRobot("r1", 11, Pose2D(-0.7, 0.1, 1.0)), _robots()[1])  # left, right
    written = write_multi_camera(
        tmp_path,
        side_by_side(standing, (origin, *mapped)),
        24,
        world_lines=["map_markers = [20, 21, 22]", "map_marker_size_m = 0.15"],
    )
    out = tmp_path / "poses.jsonl"
    done = _track(tmp_path, "--config", "arena.toml", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "floor-marker map of 20, 21, 22 from 2 views" in done.stderr
    truth = _truth(written)
    lines = _lines(out)
    assert {line["robot"] for line in lines} == {"r1", "r2"}
    for line in lines:
        row = truth[(line["frame"], line["robot"])]
        x, y = float(row["x"]) - origin.x, float(row["y"]) - origin.y  # the origin is (0, 0)
        assert math.hypot(line["x"] - x, line["y"] - y) < 2e-3, line
    # The server's saved map (here the markers' true places) places the cameras instead.
    world = load_config(written.config).world
    markers = tuple(MappedMarker(m.marker_id, m.x - origin.x, m.y, m.yaw, 0.15) for m in mapped)
    saved = tmp_path / "saved" / "floor_map.json"
    save_map(saved, FloorMap(frame_key(world), markers, 0.05, 2, 1.8e9))
    done = _track(tmp_path, "--config", "arena.toml", "--data-dir", "saved", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert f"floor-marker map of 20, 21, 22 from {saved}" in done.stderr
    assert "views" not in done.stderr  # not mapped from the frames
    lines = _lines(out)
    assert {line["robot"] for line in lines} == {"r1", "r2"}
    for line in lines:
        row = truth[(line["frame"], line["robot"])]
        x, y = float(row["x"]) - origin.x, float(row["y"]) - origin.y
        assert math.hypot(line["x"] - x, line["y"] - y) < 2e-3, line
    # Without the map the right camera has nothing to stand on: it never locks.
    text = written.config.read_text().replace("map_markers = [20, 21, 22]\n", "")
    (tmp_path / "nomap.toml").write_text(text.replace("map_marker_size_m = 0.15\n", ""))
    done = _track(tmp_path, "--config", "nomap.toml", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "right: 24 'waiting for floor markers" in done.stderr
    assert {line["robot"] for line in _lines(out)} == {"r1"}  # the left camera still tracks


@pytest.mark.slow
@pytest.mark.timeout(300)
async def test_arena_demo_with_two_cameras_tracks_the_robots_from_both(
    tmp_path: Path, pg_database: str
) -> None:
    from arena.cli.demo_run import running_demo
    from arena.sim.demo.live import DemoOptions
    from tests.demo_kit import located_error

    options = DemoOptions(
        robots=2, cameras=2, port=free_port_block(1), data_dir=tmp_path, database_url=pg_database
    )
    located: list[CameraPose] = []
    async with running_demo(options) as demo:
        sim = demo.sim
        assert list(sim.overheads) == ["left", "right"]
        assert [c.name for c in sim.config.cameras] == ["left", "right"]
        assert sim.config.game is not None and sim.config.game.bounds_m[2] > 1.5  # wider
        unsubscribe = demo.app[BUS].subscribe(CAMERA_POSES, located.append)
        try:
            # robot1 starts at x = -0.8 (the left camera's alone), robot2 at -0.3 (the overlap).
            await eventually(
                lambda: {(p.robot, p.camera) for p in located},
                240.0,
                until=lambda seen: (
                    {("robot1", "left"), ("robot2", "left"), ("robot2", "right")} <= seen
                ),
            )
        finally:
            unsubscribe()
        truths = {name: list(r.truth) for name, r in sim.renderers.items()}
        assert {"camera left", "camera right"} <= set(sim.urls())
    errors = [
        error[0] for p in located if (error := located_error(p, truths[p.camera])) is not None
    ]
    assert len(errors) > 0.9 * len(located)
    assert max(errors) < 0.01, max(errors)
    assert {p.camera for p in located if p.robot == "robot1"} == {"left"}
