"""A camera that stops sending frames without closing its stream is "stalled", then "ok" again.

The real server and the IP Webcam simulator on loopback; the status is read where the operator
console reads it: `/state`'s camera statistics (and `/api/cameras`).
"""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest
import socketio

from arena.sim.ipwebcam.server import IpWebcamSim
from arena.sim.overhead.scenario import benchmark_spec
from arena.sim.overhead.scene import SceneRenderer
from tests.live_kit import LiveArena, arena_server
from tests.operator_kit import PASSWORD
from tests.polling import eventually


@contextlib.asynccontextmanager
async def camera_arena(
    tmp_path: Path, pg_database: str
) -> AsyncIterator[tuple[IpWebcamSim, LiveArena]]:
    """The app and its overhead camera, an IP Webcam simulator the test can pause."""
    renderer = SceneRenderer(benchmark_spec(robots=1, standing=1))
    camera = IpWebcamSim([renderer.encode(renderer.render(0.0))], fps=15)
    async with (
        camera,
        arena_server(tmp_path, pg_database, renderer, f"{camera.url}/video") as live,
    ):
        yield camera, live


class StateWatcher:
    """A `/state` client that keeps every camera status it was sent, in order."""

    def __init__(self) -> None:
        self.client = socketio.AsyncClient(reconnection=False)
        self.statuses: list[str] = []
        self.client.on("snapshot", self._take, namespace="/state")
        self.client.on("diff", self._take, namespace="/state")

    def _take(self, message: dict[str, Any]) -> None:
        for stats in message.get("camera_stats") or []:
            self.statuses.append(stats["status"])

    @property
    def now(self) -> str | None:
        return self.statuses[-1] if self.statuses else None


async def test_a_silent_camera_is_stalled_on_state_and_recovers(
    tmp_path: Path, pg_database: str
) -> None:
    async with camera_arena(tmp_path, pg_database) as (camera, live):
        watcher = StateWatcher()
        await watcher.client.connect(live.url("/"), namespaces=["/state"], transports=["websocket"])
        try:
            await eventually(lambda: watcher.now, 30.0, until=lambda s: s == "ok")
            camera.pause()
            await eventually(lambda: watcher.now, 10.0, until=lambda s: s == "stalled")
            assert camera.watching == 1  # the stream is open, it just sends nothing
            stats = await live.camera_stats()
            assert stats["status"] in ("stalled", "offline"), stats
            assert stats["source_status"] in ("streaming", "offline")
            if stats["status"] == "stalled":
                assert stats["detail"].startswith("no frame for ")
                assert stats["fps"] == 0.0
            # Once stalled, never a stale "ok" while the camera is silent: the next reports
            # (every 0.5 s, each with a longer silence) say stalled, then offline.
            stalled_at = len(watcher.statuses)
            await eventually(lambda: len(watcher.statuses) >= stalled_at + 3, 10.0)
            assert set(watcher.statuses[stalled_at:]) <= {"stalled", "offline"}, watcher.statuses
            camera.resume()
            await eventually(lambda: watcher.now, 30.0, until=lambda s: s == "ok")
        finally:
            await watcher.client.disconnect()


@pytest.mark.browser
async def test_the_console_shows_a_silent_camera_stalled_then_ok(
    browser_page, tmp_path: Path, pg_database: str
) -> None:
    async with camera_arena(tmp_path, pg_database) as (camera, live):
        page = browser_page
        await page.goto(live.url("/operator"))
        await page.fill("#password", PASSWORD)
        await page.click("#login button[type=submit]")
        status = "document.querySelector('#cameras tbody tr')?.cells[1].textContent ?? ''"
        await page.wait_for_function(f"{status} === 'ok'", timeout=30_000)
        camera.pause()
        await page.wait_for_function(f"{status}.startsWith('stalled: no frame for ')")
        await page.screenshot(path=str(tmp_path / "console-stalled.png"), full_page=True)
        camera.resume()
        await page.wait_for_function(f"{status} === 'ok'", timeout=30_000)
