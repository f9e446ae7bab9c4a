"""The operator console's robot video in Chromium against the real server and relay: a robot's
camera on demand with its stamped pose and latency, frames that arrive and change, switching to a
robot without a camera, Stop and signing out ending the watch on the server."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from arena.app.keys import RELAY
from tests.game_server_kit import ROBOT_CAMERA_SHADES, game_arena
from tests.operator_kit import PASSWORD
from tests.pages_kit import LAPTOP, Pages
from tests.polling import eventually

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(180)]

# The console's video canvas, its middle's median grey level (the JPEGs are flat grey).
LEVEL = """() => {
  const c = document.getElementById('video');
  const d = c.getContext('2d').getImageData(c.width / 4, c.height / 4, c.width / 2, c.height / 2).data;
  const grey = [];
  for (let i = 0; i < d.length; i += 4 * 97) grey.push((d[i] + d[i + 1] + d[i + 2]) / 3);
  grey.sort((a, b) => a - b);
  return grey[grey.length >> 1];
}"""
CAPTION = re.compile(
    r"frame (\d+) · x (-?\d+\.\d{3}) m · y (-?\d+\.\d{3}) m · yaw (-?\d+\.\d)° · latency (\d+) ms"
)


async def test_the_console_shows_a_robots_video_on_demand(
    pages: Pages, pg_database: str, tmp_path: Path
) -> None:
    async with game_arena(tmp_path, pg_database, robots=2, robot_camera=True) as arena:
        relay = arena.live.app[RELAY]
        console = await pages.open(f"{arena.base_url}/operator", LAPTOP)
        await console.wait_for_selector("#login:not([hidden])")
        await console.fill("#password", PASSWORD)
        await console.click("#login button[type=submit]")
        await console.wait_for_selector("#console:not([hidden])")
        await console.wait_for_function(
            "document.querySelectorAll('#video-robot option').length === 3"
        )
        assert await console.text_content("#video-status") == "Not watching: choose a robot."
        assert relay.stats()["r1"]["viewers"] == 0

        # r1's camera: its frames are drawn (the picture changes with them), the caption has the
        # pose stamped on the frame (r1 stands at about (-0.9, -0.45)) and its latency.
        await console.select_option("#video-robot", "r1")
        await console.wait_for_function("window.arenaVideo.frames >= 3", timeout=10_000)
        assert relay.stats()["r1"]["viewers"] == 1
        await console.wait_for_selector('#video-status:has-text("r1\'s camera: streaming")')
        levels = set()
        shown = await console.evaluate("arenaVideo.frames")
        for _ in range(5):
            await console.wait_for_function(f"window.arenaVideo.frames > {shown}")
            shown = await console.evaluate("arenaVideo.frames")
            level = await console.evaluate(LEVEL)
            assert min(abs(level - shade) for shade in ROBOT_CAMERA_SHADES) <= 6, level
            levels.add(min(ROBOT_CAMERA_SHADES, key=lambda shade: abs(level - shade)))
        assert len(levels) >= 2, levels
        text, header = await console.evaluate(
            "[document.getElementById('video-caption').textContent, arenaVideo.header]"
        )
        caption = CAPTION.fullmatch(text)
        assert caption is not None, text
        seq, x, y, _, latency = (float(v) for v in caption.groups())
        assert seq >= 3 and abs(x + 0.9) < 0.05 and abs(y + 0.45) < 0.05, caption.groups()
        assert header["seq"] == seq and 0 <= header["age_s"] * 1000 <= latency + 1 < 2000
        assert await console.text_content("#video-size") == "640x480 (not calibrated)"
        await console.locator("#video-card").scroll_into_view_if_needed()
        await pages.shot(console, "operator-video")

        # Switching: r2 has no camera (said in words); r1 is no longer watched, nor pulled.
        await console.select_option("#video-robot", "r2")
        await console.wait_for_selector("#video-status:has-text('r2 has no camera.')")
        await eventually(lambda: relay.stats()["r1"]["viewers"] == 0, timeout_s=20)
        await eventually(lambda: not relay.stats()["r1"]["pulling"], timeout_s=20)
        assert await console.evaluate("[arenaVideo.robot, arenaVideo.frames]") == ["r2", 0]
        assert await console.text_content("#video-caption") == ""

        # Back to r1, then Stop: the server stops sending and pulling.
        await console.select_option("#video-robot", "r1")
        await console.wait_for_function("window.arenaVideo.frames >= 2", timeout=10_000)
        await console.click("#video-stop")
        await eventually(lambda: not relay.stats()["r1"]["pulling"], timeout_s=20)
        assert relay.stats()["r1"]["viewers"] == 0
        assert await console.text_content("#video-status") == "Not watching: choose a robot."
        assert await console.input_value("#video-robot") == ""

        # Watching when the console closes (sign-out): the watch ends with its connection.
        await console.select_option("#video-robot", "r1")
        await eventually(lambda: relay.stats()["r1"]["viewers"] == 1, timeout_s=20)
        await console.click("#logout")
        await console.wait_for_selector("#login:not([hidden])")
        await eventually(lambda: relay.stats()["r1"]["viewers"] == 0, timeout_s=20)
        await eventually(lambda: not relay.stats()["r1"]["pulling"], timeout_s=20)
        assert await console.locator("#video").count() == 0
        assert pages.errors == []
