"""The floor map in the running server: the first start maps the floor from the camera's MJPEG
stream and saves it, the operator's REST route shows it and maps again (others refused), and the
console's Floor map panel in Chromium shows the markers and maps again with its button."""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from arena.sim.ipwebcam.server import IpWebcamSim
from arena.sim.overhead.scenario import MAP_MARKERS, map_keys, mapped_spec
from arena.sim.overhead.scene import SceneRenderer
from tests.live_kit import LiveArena, arena_server
from tests.operator_kit import PASSWORD

MAP_IDS = tuple(m.marker_id for m in MAP_MARKERS)
pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]


@contextlib.asynccontextmanager
async def mapped_arena(tmp_path: Path, pg_database: str) -> AsyncIterator[LiveArena]:
    spec = mapped_spec()
    renderer = SceneRenderer(spec)
    camera = IpWebcamSim([renderer.encode(renderer.render(0.0))], fps=15)
    async with (
        camera,
        arena_server(
            tmp_path,
            pg_database,
            renderer,
            f"{camera.url}/video",
            ports=len(spec.robots) + 1,
            world_keys=map_keys(MAP_IDS),
        ) as live,
    ):
        yield live


async def login(live: LiveArena) -> None:
    async with live.http.post(
        live.url("/api/operator/login"), json={"password": PASSWORD}
    ) as response:
        assert response.status == 200


async def test_the_first_start_maps_the_floor_and_the_operator_maps_it_again(
    tmp_path: Path, pg_database: str
) -> None:
    async with mapped_arena(tmp_path, pg_database) as live:
        status, body = await live.get_json("/api/operator/floor-map")
        assert status in (401, 403), body
        async with live.http.post(live.url("/api/operator/floor-map")) as refused:
            assert refused.status in (401, 403)
        await login(live)
        body = await live.poll("/api/operator/floor-map", lambda b: b["map"], timeout_s=120)
        assert body["enabled"] and body["error"] == ""
        mapped = {m["id"]: m for m in body["map"]["markers"]}
        assert sorted(mapped) == list(MAP_IDS)
        for truth in MAP_MARKERS:
            got = mapped[truth.marker_id]
            assert math.hypot(got["x"] - truth.x, got["y"] - truth.y) < 3e-3
        saved = json.loads((tmp_path / "data" / "floor_map.json").read_text(encoding="utf-8"))
        assert saved["version"] == 1 and saved["frame"] == "origin_marker 10 0.15"
        # Mapping again: accepted, a second request while it runs is a conflict.
        async with live.http.post(live.url("/api/operator/floor-map")) as again:
            assert again.status == 202
        async with live.http.post(live.url("/api/operator/floor-map")) as busy:
            assert busy.status == 409 and "already" in (await busy.json())["error"]
        before = body["map"]["created"]
        body = await live.poll(
            "/api/operator/floor-map",
            lambda b: not b["mapping"] and b["map"]["created"] != before,
            timeout_s=120,
        )
        assert sorted(m["id"] for m in body["map"]["markers"]) == list(MAP_IDS)


@pytest.mark.browser
async def test_the_console_shows_the_map_and_maps_again(
    browser_page, pg_database: str, tmp_path: Path
) -> None:
    async with mapped_arena(tmp_path, pg_database) as live:
        page = browser_page
        await page.goto(str(live.server.make_url("/operator")))
        await page.fill("#password", PASSWORD)
        await page.click("#login button[type=submit]")
        await page.wait_for_function(
            "document.querySelectorAll('#floor-map-markers tr').length === 4", timeout=120_000
        )
        state = await page.text_content("#floor-map-state")
        assert state is not None and state.startswith("4 markers")
        first = await page.text_content("#floor-map-markers tr td:nth-child(1)")
        assert first == str(MAP_IDS[0])
        await page.click("#floor-map-remap")
        await page.wait_for_function(
            "document.querySelector('#floor-map-state').textContent.startsWith('mapping')",
            timeout=30_000,
        )
        await page.wait_for_function(
            "document.querySelector('#floor-map-state').textContent.startsWith('4 markers')",
            timeout=120_000,
        )
        card = page.locator("#floor-map-card")
        await card.screenshot(path=str(tmp_path / "console-floor-map.png"))
