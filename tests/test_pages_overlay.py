"""The player page's overlay lands on the robot's own video: the demo's simulated arena against the
real server (live overhead camera, real localization, the pose-stamped relay, first-person IP
Webcam cameras whose floor has painted discs, robots over TCP), /play in Chromium; in screenshots
the overlay's ring around each painted disc's floor point is centred on the disc in the video
within 3 px, with the robot standing and while it turns."""

from __future__ import annotations

import json
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from arena.cli.demo_run import running_demo
from arena.model.types import wrap_angle
from arena.sim.demo.live import DemoOptions
from arena.sim.ports import free_port_block
from tests.live_kit import SLOW_BROWSER_S
from tests.overlay_kit import Registration, drive, player_with_rings, registrations, still
from tests.pages_kit import Pages
from tests.polling import eventually

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(600)]

TOLERANCE_PX = 3.0
# The ring against the model's projection of the frame's own stamp: the ring's own rasterisation
# (up to 0.8 px against the exact centroid, in the harness); a frame drawn under the previous
# frame's pose is 5 px off while it turns.
PAGE_TOLERANCE_PX = 2.0
TURN_WHEEL_RAD_S = 0.2  # the robot turns on the spot at about 0.1 rad/s


class Shots:
    """The screenshots measured; the worst one kept as an artifact."""

    def __init__(self, pages: Pages, name: str) -> None:
        self.pages, self.name = pages, name
        self.found: list[Registration] = []
        self.worst_px = -1.0

    async def take(self, page, mount) -> None:
        shot, pose, t = await still(page)
        try:
            found = registrations(shot, pose, mount, t)
        except AssertionError:
            cv2.imwrite(str(self.pages.artifacts / f"{self.name}-missing.png"), shot)
            raise
        self.found += found
        if found and max(r.error_px for r in found) > self.worst_px:
            self.worst_px = max(r.error_px for r in found)
            cv2.imwrite(str(self.pages.artifacts / f"{self.name}-worst.png"), shot)

    def figures(self) -> dict[str, object]:
        """n, p50 and max of each error, for the artifacts."""
        out: dict[str, object] = {"n": len(self.found)}
        for key in ("error_px", "page_px", "video_px"):
            values = [getattr(r, key) for r in self.found] or [float("nan")]
            out[key] = {"p50": round(float(np.median(values)), 2), "max": round(max(values), 2)}
        return out

    def check(self, at_least: int) -> None:
        found = self.found
        assert len(found) >= at_least, f"{self.name}: a disc in view in only {len(found)} shots"
        rows = sorted(found, key=lambda r: -r.error_px)
        worst = "; ".join(str(r) for r in rows[:4])
        assert max(r.page_px for r in found) <= PAGE_TOLERANCE_PX, f"{self.name}: {worst}"
        assert rows[0].error_px <= TOLERANCE_PX, f"{self.name} ({len(found)} shots): {worst}"


async def test_the_overlay_lands_on_the_painted_floor_standing_and_turning(
    pages: Pages, pg_database: str, tmp_path: Path
) -> None:
    options = DemoOptions(
        robots=2,
        port=free_port_block(1),
        data_dir=tmp_path / "demo",
        database_url=pg_database,
        silent_client_s=SLOW_BROWSER_S,
    )
    turning, standing = Shots(pages, "turning"), Shots(pages, "standing")
    async with running_demo(options) as demo:
        robot = demo.sim.robots[1]  # robot2 at (-0.3, -0.4) facing +y; the blue disc at (0, -0.45)
        mount = demo.sim.config.robot(robot.name).camera_mount()
        async with player_with_rings(demo, pages.browser) as play:
            # Facing east 0.5 m west of the blue disc (quickly: a turn right, backwards), then
            # slow turns left, right and left: the disc crosses the view three times.
            await drive(play, 1.0, -1.0)
            await eventually(lambda: robot.pose.yaw < 0.05, timeout_s=30)
            await drive(play, -2.0, -2.0)
            await eventually(lambda: robot.pose.x < -0.5, timeout_s=30)
            await drive(play, 0.0, 0.0)
            await play.wait_for_timeout(1500)  # the track settles after the quick moves
            for wheel, done in (
                (-TURN_WHEEL_RAD_S, 0.3),
                (TURN_WHEEL_RAD_S, -0.5),
                (-TURN_WHEEL_RAD_S, -0.1),
            ):
                await drive(play, wheel, -wheel)
                await play.wait_for_timeout(1000)  # the video shown is of the turn by now
                give_up = time.monotonic() + 60
                while wrap_angle(done - robot.pose.yaw) * wheel < 0 and time.monotonic() < give_up:
                    await turning.take(play, mount)
            await drive(play, 0.0, 0.0)
            await eventually(lambda: robot.pose_at[2] == (0.0, 0.0))  # the wheels have stopped
            await play.wait_for_timeout(1500)  # the track settles on the standing robot
            for _ in range(4):
                await standing.take(play, mount)
            stats = await play.evaluate("arenaPlayer.player.view.stats.summary()")
    figures = {"turning": turning.figures(), "standing": standing.figures(), "stats": stats}
    (pages.artifacts / "registration.json").write_text(json.dumps(figures))
    turning.check(at_least=5)
    standing.check(at_least=4)
    # Frames the server had no pose for are not drawn under another frame's pose while posed
    # ones keep coming (the page holds the last posed frame instead).
    assert stats["unposed_frames"] == 0, stats
