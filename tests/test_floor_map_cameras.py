"""The floor map live with two cameras: the real server, two IP Webcam simulators streaming rendered
1080p views of a 3.2 m arena where only the left camera sees the origin marker and the right one
only map markers.

The first start maps the floor from both streams, saves floor_map.json and places the right camera
by the map; a robot is tracked from the left camera's side through the overlap to the right
camera's side; the operator maps again; a restart reuses the file. Then the faults: the right
camera moved (it notices and places itself again), a map marker moved (left out, mapping again puts
it right) and one covered, the left camera lost mid-run (the right one, placed by the map alone,
keeps tracking). The console shows which markers placed each camera.
"""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pytest
from aiohttp import ClientSession, CookieJar
from aiohttp.test_utils import TestServer

from arena.app import build_app
from arena.app.keys import BUS
from arena.bus import CAMERA_POSES
from arena.config import load_config
from arena.model.types import CameraPose, Pose2D
from arena.sim.ipwebcam.server import IpWebcamSim
from arena.sim.overhead.multi import multi_camera_toml, side_by_side
from arena.sim.overhead.scene import DriveSegment, FloorMarker, SceneRenderer, ScriptedRobot
from arena.vision.floor_map import FloorMap, MappedMarker
from arena.vision.floor_map_file import frame_key, save_map
from tests.config_kit import loopback_gateway, tables_of, write_config
from tests.operator_kit import PASSWORD, sign_in_console
from tests.polling import eventually

pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]

ORIGIN = FloorMarker(10, -1.1, 0.0, 0.15)  # the left camera's alone
MAPPED = (
    FloorMarker(20, -0.25, 0.45, 0.15),  # in the overlap
    FloorMarker(21, 0.25, -0.45, 0.15),  # in the overlap
    FloorMarker(22, 1.15, 0.45, 0.15),  # the right camera's alone
)
MAP_IDS = [m.marker_id for m in MAPPED]
KICKED = replace(MAPPED[2], x=MAPPED[2].x - 0.04, yaw=0.2)  # marker 22 bumped 4 cm and turned
# r1 stands at x = -1.5 (only the left camera sees it), 0.0 (both) and 1.4 (only the right one).
ROBOT = ScriptedRobot(
    "r1",
    11,
    Pose2D(-1.5, -0.1, 0.0),
    (
        DriveSegment(1.0, 0.0, 0.0),
        DriveSegment(1.0, 1.5, 0.0),
        DriveSegment(1.0, 0.0, 0.0),
        DriveSegment(1.0, 1.4, 0.0),
        DriveSegment(1.0, 0.0, 0.0),
    ),
)
STATIONS = (0.5, 2.5, 4.5)  # render times: standing still, no motion blur
SEEN_BY = ({"left"}, {"left", "right"}, {"right"})
LEFT_ALONE, OVERLAP, RIGHT_ALONE = STATIONS


def world_xy(x: float, y: float) -> tuple[float, float]:
    """Scene coordinates in the world frame of the origin marker (it lies unturned)."""
    return x - ORIGIN.x, y - ORIGIN.y


def truth(t: float) -> tuple[float, float]:
    pose = ROBOT.pose(t)
    return world_xy(pose.x, pose.y)


def cameras(floor: tuple[FloorMarker, ...] = (ORIGIN, *MAPPED)):
    return side_by_side((ROBOT,), floor)


# The right camera moved: shifted, turned, higher; it still sees the three map markers.
MOVED = {"look_at": (0.95, 0.05), "tilt_deg": 4.0, "roll_deg": -1.0, "camera_height_m": 2.1}


@dataclass(frozen=True)
class Scenes:
    """Every JPEG the cameras show, by (camera, variant, render time)."""

    frames: dict[tuple[str, str, float], bytes]
    calibrations: dict[str, SceneRenderer]


def _render(frames: dict, name: str, variant: str, spec: Any, times: tuple[float, ...]) -> Any:
    renderer = SceneRenderer(spec)
    for t in times:
        frames[(name, variant, t)] = renderer.encode(renderer.render(t))
    return renderer


@pytest.fixture(scope="module")
def scenes() -> Scenes:
    frames: dict[tuple[str, str, float], bytes] = {}
    left, right = cameras()
    calibrations = {
        "left": _render(frames, "left", "base", left.spec, STATIONS),
        "right": _render(frames, "right", "base", right.spec, STATIONS),
    }
    uncovered = (ORIGIN, MAPPED[0], MAPPED[1], KICKED)
    covered = (ORIGIN, MAPPED[0], KICKED)  # a box on marker 21
    _render(frames, "right", "moved", replace(right.spec, **MOVED), (RIGHT_ALONE,))
    moved_kicked = replace(right.spec, floor_markers=uncovered, **MOVED)
    _render(frames, "right", "moved kicked", moved_kicked, (RIGHT_ALONE,))
    _render(frames, "right", "kicked", replace(right.spec, floor_markers=uncovered), (RIGHT_ALONE,))
    moved_covered = replace(right.spec, floor_markers=covered, **MOVED)
    _render(frames, "right", "moved covered", moved_covered, (RIGHT_ALONE,))
    _render(frames, "left", "covered", replace(left.spec, floor_markers=covered), (RIGHT_ALONE,))
    return Scenes(frames, calibrations)


@dataclass
class Views:
    """What each simulated camera streams now (the test switches it)."""

    scenes: Scenes
    now: dict[str, bytes] = field(default_factory=dict)

    def show(self, name: str, variant: str, t: float) -> None:
        self.now[name] = self.scenes.frames[(name, variant, t)]

    def frame(self, name: str) -> Callable[[int], bytes]:
        return lambda index: self.now[name]


@dataclass
class Arena:
    """The running server, its HTTP client (signed in) and the camera poses it published."""

    server: TestServer
    http: ClientSession
    camera_poses: list[CameraPose]

    def url(self, path: str) -> str:
        return f"http://{self.server.host}:{self.server.port}{path}"

    async def get(self, path: str) -> Any:
        async with self.http.get(self.url(path)) as response:
            assert response.status == 200, await response.text()
            return await response.json()

    async def post(self, path: str) -> int:
        async with self.http.post(self.url(path)) as response:
            return response.status

    async def floor_map(self, until: Callable[[Any], Any], timeout_s: float = 300) -> Any:
        return await eventually(
            lambda: self.get("/api/operator/floor-map"), timeout_s, 0.2, until=until
        )

    async def cameras(self, until: Callable[[dict[str, Any]], Any], timeout_s: float = 180) -> Any:
        async def stats() -> dict[str, Any]:
            body = await self.get("/api/cameras")
            return {c["name"]: c["stats"] or {} for c in body["cameras"]}

        return await eventually(stats, timeout_s, 0.2, until=until)

    async def refresh(self, *names: str) -> None:
        """Place these cameras again (the operator's refresh) once they process what they
        show now: a few frames after the switch, so that no earlier frame goes into the lock."""
        counts = await self.cameras(lambda s: True)
        await self.cameras(
            lambda s: all(s[n]["frames"] >= counts[n]["frames"] + 3 for n in names), 60
        )
        for name in names:
            assert await self.post(f"/api/cameras/{name}/refresh") == 202

    def measured(self, since: int, t: float, cameras: set[str], count: int = 3) -> bool:
        """Whether `cameras` measured r1 where it stands at render time `t` since pose `since`
        (`count` times each), and no other camera did."""
        near = [p for p in self.camera_poses[since:] if p.robot == "r1" and _near(p.pose, t)]
        by = {c: sum(p.camera == c for p in near) for c in {p.camera for p in near}}
        assert set(by) <= cameras, by
        return set(by) == cameras and min(by.values()) >= count

    async def tracked(self, t: float, since: int, cameras: set[str]) -> None:
        """Wait until `cameras` measured r1 at render time `t` and its track is there."""
        await eventually(lambda: self.measured(since, t, cameras), 120, 0.1, until=bool)

        async def pose() -> dict[str, Any]:
            robots = (await self.get("/api/robots"))["robots"]
            return next(r["pose"] for r in robots if r["name"] == "r1") or {}

        tracked = await eventually(
            pose, 60, 0.1, until=lambda p: p and _near(Pose2D(**p["pose"]), t, 2e-3)
        )
        assert not tracked["stale"]


def _near(pose: Pose2D, t: float, tolerance_m: float = 2e-3) -> bool:
    x, y = truth(t)
    return math.hypot(pose.x - x, pose.y - y) < tolerance_m


def cameras_config(tmp_path: Path, sims: dict[str, IpWebcamSim], scenes: Scenes) -> Path:
    for name, renderer in scenes.calibrations.items():
        renderer.model.save(tmp_path / f"{name}.yaml")
    text = multi_camera_toml(
        cameras(),
        {name: f"{sim.url}/video" for name, sim in sims.items()},
        {name: f"{name}.yaml" for name in sims},
        [f"map_markers = {MAP_IDS}", "map_marker_size_m = 0.15"],
    )
    return write_config(
        tmp_path / "arena.toml",
        tables_of(text),
        {
            "server": {"data_dir": "data"},
            "gateway": loopback_gateway(4),
            "operator": {"password": PASSWORD},
            "hub": {"silent_client_s": 30},
        },
    )


@contextlib.asynccontextmanager
async def camera_sims(views: Views) -> AsyncIterator[dict[str, IpWebcamSim]]:
    async with contextlib.AsyncExitStack() as stack:
        sims = {}
        for name in ("left", "right"):
            sim = IpWebcamSim(views.frame(name), fps=10)
            sims[name] = await stack.enter_async_context(sim)
        yield sims


@contextlib.asynccontextmanager
async def serving(config: Path, database_url: str) -> AsyncIterator[Arena]:
    """The whole app on `config`, an operator signed in."""
    app = build_app(load_config(config), database_url=database_url)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    poses: list[CameraPose] = []
    unsubscribe = app[BUS].subscribe(CAMERA_POSES, poses.append)
    try:
        async with ClientSession(cookie_jar=CookieJar(unsafe=True)) as http:
            arena = Arena(server, http, poses)
            async with http.post(
                arena.url("/api/operator/login"), json={"password": PASSWORD}
            ) as response:
                assert response.status == 200
            yield arena
    finally:
        unsubscribe()
        await server.close()


def placed(
    stats: dict[str, Any], name: str, markers: list[int], left_out: list[int] | None = None
) -> bool:
    """Whether camera `name` is tracking, placed by exactly `markers` with `left_out` left out."""
    camera = stats.get(name) or {}
    placement = camera.get("placement") or {}
    return (
        camera.get("status") == "ok"
        and placement.get("markers") == markers
        and placement.get("left_out") == (left_out or [])
    )


def middle(stats: dict[str, Any]) -> tuple[float, float]:
    """The mean of a camera's floor outline's points."""
    xs, ys = zip(*stats["view_m"], strict=True)
    return sum(xs) / len(xs), sum(ys) / len(ys)


def true_map(config: Path, markers: tuple[FloorMarker, ...] = MAPPED) -> FloorMap:
    world = load_config(config).world
    mapped = tuple(
        MappedMarker(m.marker_id, *world_xy(m.x, m.y), m.yaw, m.size_m, 2) for m in markers
    )
    return FloorMap(frame_key(world), mapped, 0.05, 2, 1.8e9)


def assert_map(body: dict[str, Any], markers: tuple[FloorMarker, ...]) -> None:
    assert [m["id"] for m in body["map"]["markers"]] == [m.marker_id for m in markers]
    for got, want in zip(body["map"]["markers"], markers, strict=True):
        x, y = world_xy(want.x, want.y)
        assert math.hypot(got["x"] - x, got["y"] - y) < 3e-3, (got, want)
        assert abs(math.remainder(got["yaw"] - want.yaw, math.tau)) < math.radians(0.5), got


async def test_two_cameras_map_the_floor_track_across_and_reuse_the_map(
    tmp_path: Path, pg_database: str, scenes: Scenes
) -> None:
    views = Views(scenes)
    for name in ("left", "right"):
        views.show(name, "base", LEFT_ALONE)
    async with camera_sims(views) as sims:
        config = cameras_config(tmp_path, sims, scenes)
        saved = tmp_path / "data" / "floor_map.json"
        async with serving(config, pg_database) as arena:
            # The first start maps the floor from both cameras and saves the map.
            body = await arena.floor_map(lambda b: b["map"] and not b["mapping"])
            assert body["enabled"] and body["error"] == "" and body["map"]["views"] == 2
            assert_map(body, MAPPED)
            assert json.loads(saved.read_text())["created"] == body["map"]["created"]
            # The right camera sees no origin marker: the map alone places it.
            stats = await arena.cameras(
                lambda s: placed(s, "left", [10, 20, 21]) and placed(s, "right", MAP_IDS)
            )
            assert stats["right"]["placement"]["map_markers"] == MAP_IDS
            assert stats["left"]["placement"]["map_markers"] == [20, 21]
            for name in ("left", "right"):
                assert 0 < stats[name]["placement"]["reprojection_px"] < 1, stats[name]
            # r1 from where only the left camera sees it, through the overlap, to the right.
            for t, seen_by in zip(STATIONS, SEEN_BY, strict=True):
                since = len(arena.camera_poses)
                for name in ("left", "right"):
                    views.show(name, "base", t)
                await arena.tracked(t, since, seen_by)

            # The operator maps again: a new map, saved, the same markers.
            first = body["map"]["created"]
            assert await arena.post("/api/operator/floor-map") == 202
            body = await arena.floor_map(
                lambda b: not b["mapping"] and b["map"]["created"] != first
            )
            assert body["error"] == "" and body["map"]["views"] == 2
            assert_map(body, MAPPED)
            assert json.loads(saved.read_text())["created"] == body["map"]["created"]
            await arena.cameras(lambda s: placed(s, "right", MAP_IDS))
            remapped = saved.read_bytes()

        # A restart reuses the file: no mapping, the right camera placed by it at once.
        async with serving(config, pg_database) as arena:
            reused = await arena.get("/api/operator/floor-map")
            assert not reused["mapping"] and reused["map"] == body["map"]
            await arena.cameras(lambda s: placed(s, "right", MAP_IDS))
            await arena.tracked(RIGHT_ALONE, 0, {"right"})
            assert saved.read_bytes() == remapped
            assert not (await arena.get("/api/operator/floor-map"))["mapping"]


async def test_a_moved_camera_a_moved_or_covered_marker_and_a_camera_lost(
    tmp_path: Path, pg_database: str, scenes: Scenes
) -> None:
    views = Views(scenes)
    for name in ("left", "right"):
        views.show(name, "base", RIGHT_ALONE)  # r1 where only the right camera sees it
    async with camera_sims(views) as sims:
        config = cameras_config(tmp_path, sims, scenes)
        save_map(tmp_path / "data" / "floor_map.json", true_map(config))  # mapped before
        async with serving(config, pg_database) as arena:
            before = await arena.cameras(lambda s: placed(s, "right", MAP_IDS))
            await arena.tracked(RIGHT_ALONE, 0, {"right"})

            # The right camera is moved: none of its markers is where its extrinsics put them
            # any more, so it places itself again (no refresh), by the map alone.
            views.show("right", "moved", RIGHT_ALONE)
            moved = await arena.cameras(
                lambda s: (
                    placed(s, "right", MAP_IDS)
                    and s["right"]["view_m"] != before["right"]["view_m"]
                )
            )
            since = len(arena.camera_poses)
            # Its floor outline followed it: its middle shifted with the camera.
            assert math.dist(middle(moved["right"]), middle(before["right"])) > 0.1
            await arena.tracked(RIGHT_ALONE, since, {"right"})

            # Marker 22 is bumped: the camera placed again leaves it out and still tracks.
            views.show("right", "moved kicked", RIGHT_ALONE)
            await arena.refresh("right")
            since = len(arena.camera_poses)
            await arena.cameras(lambda s: placed(s, "right", [20, 21], left_out=[22]))
            await arena.tracked(RIGHT_ALONE, since, {"right"})
            # Mapping again puts it where it lies now, and the camera uses it again.
            first = (await arena.get("/api/operator/floor-map"))["map"]["created"]
            assert await arena.post("/api/operator/floor-map") == 202
            body = await arena.floor_map(
                lambda b: not b["mapping"] and b["map"]["created"] != first
            )
            assert_map(body, (*MAPPED[:2], KICKED))
            await arena.cameras(lambda s: placed(s, "right", MAP_IDS))

            # A box on marker 21: both cameras placed again by the markers they still see.
            views.show("right", "moved covered", RIGHT_ALONE)
            views.show("left", "covered", RIGHT_ALONE)
            await arena.refresh("left", "right")
            since = len(arena.camera_poses)
            await arena.cameras(
                lambda s: placed(s, "left", [10, 20]) and placed(s, "right", [20, 22])
            )
            await arena.tracked(RIGHT_ALONE, since, {"right"})

            # The left camera, the only one that sees the origin, is lost: the right one, tied
            # to the world by the map alone, keeps tracking r1.
            await sims["left"].stop()
            await arena.cameras(lambda s: s["left"].get("status") != "ok", 60)
            since = len(arena.camera_poses)
            await arena.tracked(RIGHT_ALONE, since, {"right"})
            stats = await arena.cameras(lambda s: True)
            assert stats["right"]["status"] == "ok" and stats["left"]["status"] != "ok"


@pytest.mark.browser
async def test_the_console_shows_which_markers_placed_each_camera(
    browser_page, tmp_path: Path, pg_database: str, scenes: Scenes
) -> None:
    views = Views(scenes)
    views.show("left", "base", OVERLAP)
    views.show("right", "kicked", RIGHT_ALONE)  # marker 22 moved since the map was made
    async with camera_sims(views) as sims:
        config = cameras_config(tmp_path, sims, scenes)
        save_map(tmp_path / "data" / "floor_map.json", true_map(config))
        async with serving(config, pg_database) as arena:
            await arena.cameras(
                lambda s: placed(s, "left", [10, 20, 21]) and placed(s, "right", [20, 21], [22])
            )
            page = browser_page
            await sign_in_console(page, arena.url("/operator"))
            cells = "#cameras tbody td:nth-child(8) .placement"
            await page.wait_for_function(
                f"document.querySelectorAll('{cells}').length === 2", timeout=60_000
            )
            left, right = await page.locator(cells).all_text_contents()
            assert left.startswith("origin 10 + map 20, 21 · ") and left.endswith(" px"), left
            assert right.startswith("map 20, 21 · ") and right.endswith(" · left out 22"), right
            flagged = page.locator(f"{cells}[data-left-out]")
            assert (
                await flagged.count() == 1 and await flagged.get_attribute("data-left-out") == "22"
            )
            # (One evaluation: the table is drawn again with every update.)
            colour = await page.evaluate(
                f"getComputedStyle(document.querySelector('{cells}[data-left-out]')).color"
            )
            assert colour == "rgb(179, 38, 30)", colour
            await page.screenshot(path=str(tmp_path / "console-placed-by.png"), full_page=True)
