"""The player page draws a turning robot's video with the pose the robot had when each frame was
captured: the demo's arena through the real server (overhead camera located live, robots over TCP,
the video relay), the robot's own camera served as the phone app serves it — no X-Timestamp, a
constant 50 ms late, configured as its `camera_latency_s` — and /play in Chromium. For every video
frame the page draws while the robot turns on the spot to and fro at 30 deg/s, the pose the page
drew it with (its own state, `view.pose`, with the frame's capture time) is compared with the
simulator's true pose at that time, as the pixels a floor point 0.5 m ahead moves in the 640x480
video between the two."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import numpy as np
import pytest

from arena.cli.demo_run import running_demo
from arena.model.fpv import project_world_points
from arena.model.types import Pose2D, wrap_angle
from arena.sim.demo.live import DemoOptions
from arena.sim.fpv.world import DEFAULT_INTRINSICS
from arena.sim.ports import free_port_block
from tests.live_kit import SLOW_BROWSER_S
from tests.overlay_kit import TickLog, drive, hold_the_lobby, player_with_rings
from tests.pages_kit import Pages
from tests.polling import eventually

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(420)]

RATE = math.radians(30.0)
SWEEP = (-0.45, 0.25)  # headings (rad) the turn reverses at
FRAMES = 60  # drawn while turning
# Generous: a frame drawn with the pose of the frame before (66 ms at 15 fps) is 18 px off, with
# the odometry's pose at the newest input instead of the frame's up to 25 px while a turn
# reverses. At a load average of 34 (the overhead camera's poses 0.2 s late, so that most frames
# are stamped past the newest one) the median was 2.1 px and the steady turn's p90 4.1 px.
MEDIAN_PX = 4.0
STEADY_P90_PX = 8.0
STEADY_S = 0.25  # a frame this close to a reversal is not of a steady turn

_RECORD = """() => {
  const view = arenaPlayer.player.view;
  window.drawnPoses = [];
  const previous = view.onFrameDrawn;
  let unposed = view.stats.unposed;
  view.onFrameDrawn = (pose) => {
    previous?.(pose);
    const own = view.stats.unposed === unposed;  // drawn with its own stamped pose
    unposed = view.stats.unposed;
    if (own && pose.t !== null) window.drawnPoses.push({ ...pose });
  };
}"""


def _pixels_between(drawn: Pose2D, true: Pose2D, mount) -> float:
    """How far a floor point 0.5 m ahead of the true camera lands from where the drawn pose puts
    it, in undistorted video pixels."""
    ahead = np.array([[true.x + 0.5 * math.cos(true.yaw), true.y + 0.5 * math.sin(true.yaw), 0.0]])
    a = project_world_points(ahead, drawn, mount, DEFAULT_INTRINSICS, False)
    b = project_world_points(ahead, true, mount, DEFAULT_INTRINSICS, False)
    return float(np.linalg.norm(a - b))


async def test_a_turning_robot_is_drawn_with_its_pose_at_each_frame_s_capture_time(
    pages: Pages, pg_database: str, tmp_path: Path
) -> None:
    options = DemoOptions(
        robots=2,
        port=free_port_block(1),
        data_dir=tmp_path / "demo",
        database_url=pg_database,
        fpv_latency_s=0.05,
        fpv_stamps=False,
        silent_client_s=SLOW_BROWSER_S,
    )
    async with running_demo(options) as demo:
        hold_the_lobby(demo)
        robot = demo.sim.robots[1]
        mount = demo.sim.config.robot(robot.name).camera_mount()
        model = robot.model
        wheel = RATE * model.wheel_distance_m / (2 * model.wheel_radius_m)
        log = TickLog(robot)
        watcher = asyncio.create_task(log.run())
        try:
            async with player_with_rings(demo, pages.browser) as play:
                await play.evaluate(_RECORD)
                direction = 1.0
                await drive(play, -wheel, wheel)

                async def drawn() -> int:
                    nonlocal direction
                    yaw = wrap_angle(robot.pose.yaw)
                    if (direction > 0 and yaw > SWEEP[1]) or (direction < 0 and yaw < SWEEP[0]):
                        direction = -direction
                        await drive(play, -direction * wheel, direction * wheel)
                    return await play.evaluate("window.drawnPoses.length")

                await eventually(drawn, timeout_s=120, interval_s=0.01, until=lambda n: n >= FRAMES)
                await drive(play, 0.0, 0.0)
                poses = await play.evaluate("window.drawnPoses")
        finally:
            watcher.cancel()
    errors, steady = [], []
    for p in poses[5:]:  # from once the turn is under way
        true = log.pose(p["t"])
        if true is None:
            continue
        error = _pixels_between(Pose2D(p["x"], p["y"], p["yaw"]), true, mount)
        errors.append(error)
        if log.steady(p["t"], STEADY_S):
            steady.append(error)
    assert len(errors) >= FRAMES // 2 and len(steady) >= 10, (len(errors), len(steady))
    summary = f"median {np.median(errors):.2f} px, steady p90 {np.percentile(steady, 90):.2f} px"
    assert np.median(errors) <= MEDIAN_PX, summary
    assert np.percentile(steady, 90) <= STEADY_P90_PX, summary
