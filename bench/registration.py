"""Benchmark: how well the player page's overlay lands on the robot's video through the real
server; prints JSON.

The demo's simulated arena (live overhead camera, the robots' first-person IP Webcam cameras,
robots over TCP) with the real localization and video relay; /play in headless Chromium at
960x540 with the painted discs' floor points drawn as overlay markers. robot2 turns slowly to the
right (about 0.1 rad/s) from facing +y until it faces +x, then stands. On drawn frames (the view's
drawing buffer read back in the task that drew them, the same frame drawn again with the video
alone and with the markers alone) the distance between the overlay's disc and the painted disc in
the video (`overlay_vs_video_px`: what a player sees; it includes the localization's error and the
stamping of frame and pose), and between the overlay's disc and the model's projection for the
pose stamped on the frame (`overlay_vs_model_px`: the page's own error). The issue asks for 3 px.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import shutil
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from arena.cli.demo_run import running_demo  # noqa: E402
from arena.model.fpv import CameraMount, Intrinsics  # noqa: E402
from arena.model.types import Pose2D  # noqa: E402
from arena.sim.demo import DemoOptions  # noqa: E402
from arena.sim.fpv_world import DEFAULT_INTRINSICS, DEMO_LANDMARKS  # noqa: E402
from arena.sim.ports import free_port_block  # noqa: E402
from tests.browser import CHROMIUM_ARGS, chromium_path  # noqa: E402
from tests.fpv_kit import (  # noqa: E402
    centroid,
    colour_mask,
    disc,
    expected_centroid,
    near,
    view_intrinsics,
)
from tests.game_server_kit import Browser  # noqa: E402
from tests.operator_kit import operator_cookie  # noqa: E402
from tests.pages_kit import PLAYER, play_from_home  # noqa: E402
from tests.pg import make_temp_root  # noqa: E402
from tests.polling import eventually  # noqa: E402
from tests.view_kit import Grab, grab_view, hold_full_resolution  # noqa: E402

MARKER_RADIUS_M = 0.04  # the painted discs are 0.08 m across
DISCS = [lm for lm in DEMO_LANDMARKS if lm.shape == "disc"]
VIEW = view_intrinsics(DEFAULT_INTRINSICS, PLAYER["width"], PLAYER["height"])
BELOW_HORIZON = (0.0, 0.45, 1.0, 1.0)  # the floor's part of the view: every disc in view is there
TURN_WHEEL_RAD_S = 0.2  # ±0.2 rad/s on the wheels: the robot turns at about 0.1 rad/s


def registration(grab: Grab, mount: CameraMount, view: Intrinsics) -> list[dict]:
    """Each painted disc wholly in view: where the video shows it, where the overlay drew its
    disc, and where the model puts it for the pose stamped on the frame."""
    assert grab.video is not None and grab.markers is not None
    if not grab.own_pose:
        return []  # drawn with the last frame's pose on purpose (the server had none for it)
    pose = Pose2D(grab.pose["x"], grab.pose["y"], grab.pose["yaw"])
    shape = grab.video.shape[:2]
    origin = np.array(grab.origin, float)
    overlay = np.abs(grab.markers.astype(int) - grab.video.astype(int)).max(axis=2) > 40
    found = []
    for landmark in DISCS:
        want = expected_centroid(disc(landmark.x, landmark.y, MARKER_RADIUS_M), pose, mount, view)
        if want is None:
            continue
        want = want - origin
        painted = centroid(colour_mask(grab.video, landmark.colour) & near(want, 120, shape))
        marker = centroid(overlay & near(want, 60, shape))
        found.append(
            {
                "landmark": landmark.name,
                "yaw": pose.yaw,
                "overlay_vs_video_px": float(np.linalg.norm(marker - painted)),
                "overlay_vs_model_px": float(np.linalg.norm(marker - want)),
                "video_vs_model_px": float(np.linalg.norm(painted - want)),
            }
        )
    return found


def spread(values: list[float]) -> dict[str, float | None]:
    """p50 and max (None without values)."""
    if not values:
        return {"n": 0, "p50": None, "max": None}
    return {
        "n": len(values),
        "p50": round(float(np.median(values)), 2),
        "max": round(max(values), 2),
    }


async def run(root: Path) -> dict:
    """One turn and a stand; the figures."""
    from playwright.async_api import async_playwright

    options = DemoOptions(robots=2, port=free_port_block(1), data_dir=root / "demo")
    async with async_playwright() as pw, running_demo(options) as demo:
        browser = await pw.chromium.launch(
            executable_path=chromium_path(), headless=True, args=CHROMIUM_ARGS
        )
        base = demo.sim.base_url
        robot = demo.sim.robots[1]  # robot2, at (-0.3, -0.4) facing +y; blue disc at (0, -0.45)
        rc = demo.sim.config.robot(robot.name)
        assert rc is not None
        mount = rc.camera_mount()
        # The lobby waits for everyone; robot1's player (Python) never says ready.
        operator = Browser(base)
        other = Browser(base)
        try:
            console = await operator.connect(
                "/operator", await operator_cookie(base, demo.sim.password)
            )
            assert (await console.call("countdown", {"seconds": None}, namespace="/operator"))["ok"]

            async def tracked() -> bool:
                _, body = await other.get("/api/robots")
                return all(
                    r["pose"] and not r["pose"]["stale"] and (r["link"] or {}).get("connected")
                    for r in body["robots"]
                )

            await eventually(tracked, timeout_s=60, interval_s=0.25)
            assert (await other.start())["robot"] == "robot1"
            await other.connect("/game")  # connected, so its seat stays; never ready
            context = await browser.new_context(viewport=PLAYER)
            play = await context.new_page()
            await play.goto(f"{base}/")
            await play_from_home(play, base)
            await play.wait_for_function(
                "window.arenaPlayer?.player.view.stats.arrivalMs.n >= 3", timeout=30_000
            )
            await hold_full_resolution(play)
            markers = [[lm.x, lm.y, MARKER_RADIUS_M] for lm in DISCS]
            await play.evaluate("m => arenaPlayer.player.view.world.setMarkers(m)", markers)
            # The page's own 20 Hz input stops when the window loses focus; the bench turns the
            # robot through the page's socket instead, slowly to the right.
            await play.evaluate("window.dispatchEvent(new Event('blur'))")
            await play.evaluate(
                "w => { window.turning = setInterval(() => arenaPlayer.socket.emit('drive',"
                " {left: w, right: -w}), 50); }",
                TURN_WHEEL_RAD_S,
            )
            turning: list[dict] = []
            give_up = time.monotonic() + 60
            while robot.pose.yaw > 0.1 and time.monotonic() < give_up:
                turning += registration(
                    await grab_view(play, layers=True, part=BELOW_HORIZON), mount, VIEW
                )
            await play.evaluate(
                "clearInterval(window.turning); arenaPlayer.socket.emit('drive', {left: 0, right: 0})"
            )
            await eventually(lambda: robot.wheels == (0.0, 0.0))
            await play.wait_for_timeout(2500)  # standing: the track settles (late corrections)
            standing: list[dict] = []
            for _ in range(8):
                standing += registration(
                    await grab_view(play, layers=True, part=BELOW_HORIZON), mount, VIEW
                )
            state = (await other.get("/api/game"))[1]["state"]
        finally:
            await other.close()
            await operator.close()
        await browser.close()
    key = "overlay_vs_video_px"
    return {
        "turning_overlay_vs_video_px": spread([r[key] for r in turning]),
        "standing_overlay_vs_video_px": spread([r[key] for r in standing]),
        "overlay_vs_model_px": spread([r["overlay_vs_model_px"] for r in turning + standing]),
        "turned_rad": round(max((r["yaw"] for r in turning), default=0) - robot.pose.yaw, 3),
        "game_state": state,
        "cpus": os.cpu_count(),
        "load_avg_1m": round(os.getloadavg()[0], 2),
    }


def main() -> None:
    """Parse arguments, run, print the JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args()
    root = make_temp_root("arena-bench-registration-")  # reachable by PostgreSQL's own user
    try:
        result = asyncio.run(run(root))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
