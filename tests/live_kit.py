"""A live arena for tests: the real app, its camera an MJPEG stream of a synthetic scene."""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator, Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aiohttp import ClientSession, CookieJar, web
from aiohttp.test_utils import TestServer

from arena.app import build_app
from arena.config import ArenaConfig, load_config
from arena.sim.ipwebcam.server import IpWebcamSim
from arena.sim.overhead.scenario import arena_toml, benchmark_spec
from arena.sim.overhead.scene import SceneRenderer, SceneSpec
from tests.config_kit import loopback_gateway, tables_of, write_config
from tests.operator_kit import PASSWORD
from tests.polling import eventually


@dataclass(frozen=True)
class LiveArena:
    """A running server and what a live-arena test pokes it with."""

    app: web.Application
    server: TestServer
    config: ArenaConfig
    spec: SceneSpec
    camera_url: str
    http: ClientSession

    @property
    def main_port(self) -> int:
        """The robot gateway's main port."""
        return self.config.gateway.main_port

    def url(self, path: str) -> str:
        """Absolute URL of `path` on the server, `path` as given (hostile tests send odd ones)."""
        return f"http://{self.server.host}:{self.server.port}{path}"

    async def get_json(self, path: str) -> tuple[int, Any]:
        """GET `path`; the status and the JSON body."""
        async with self.http.get(self.url(path)) as response:
            return response.status, await response.json(content_type=None)

    async def poll(self, path: str, until: Callable[[Any], Any], timeout_s: float = 20.0) -> Any:
        """GET `path` until `until(json)` holds (status 200); return that document."""
        _, body = await eventually(
            lambda: self.get_json(path),
            timeout_s,
            0.05,
            until=lambda answer: answer[0] == 200 and until(answer[1]),
        )
        return body

    async def camera_stats(self) -> dict[str, Any]:
        """The `/api/cameras` stats of the first camera (an empty dict before its first report)."""
        status, body = await self.get_json("/api/cameras")
        assert status == 200, body
        return body["cameras"][0]["stats"] or {}

    async def wait_camera(
        self, until: Callable[[dict[str, Any]], Any], timeout_s: float = 10.0
    ) -> dict[str, Any]:
        """Poll the first camera's stats until `until(stats)` holds."""
        return await eventually(
            self.camera_stats, timeout_s, 0.05, until=lambda stats: stats and until(stats)
        )


# A browser starved by a loaded machine answers pings late; the 3 s cut of a silent one would make
# it reconnect halfway through a test about something else (tests/test_socket_bounds.py and
# tests/test_slow_clients.py hold the cut itself).
SLOW_BROWSER_S = 30
SLOW_BROWSERS = {"hub": {"silent_client_s": SLOW_BROWSER_S}}


@contextlib.asynccontextmanager
async def arena_server(
    tmp_path: Path,
    database_url: str,
    renderer: SceneRenderer,
    camera_url: str,
    ports: int = 3,
    tables: Mapping[str, Any] | None = None,
    robot_cameras: dict[str, str] | None = None,
    frame: str = "origin_marker",
    world_keys: str = "",
) -> AsyncIterator[LiveArena]:
    """The whole app for `renderer`'s scene, its camera at `camera_url`, robots on free ports,
    the operator password `tests.operator_kit.PASSWORD`.

    `ports` loopback ports are taken: the gateway's main port and a pool of the rest.
    `tables`: more of arena.toml (e.g. {"game": {...}}, merged onto the kit's); `robot_cameras`: robots' own cameras;
    `frame`: the world frame ("camera": the robots' markers give the floor); `world_keys`: more
    lines of [world].
    """
    renderer.model.save(tmp_path / "calibration.yaml")
    scene = arena_toml(
        renderer.spec,
        "calibration.yaml",
        camera_url,
        robot_cameras=robot_cameras,
        frame=frame,
        world_keys=world_keys,
    )
    kit = {
        "server": {"data_dir": "data"},
        "gateway": loopback_gateway(ports),
        "operator": {"password": PASSWORD},
    }
    path = write_config(tmp_path / "arena.toml", tables_of(scene), kit, SLOW_BROWSERS, tables)
    config = load_config(path)
    app = build_app(config, database_url=database_url)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    try:
        # unsafe=True: keep cookies from an IP address (127.0.0.1), as browsers do.
        async with ClientSession(cookie_jar=CookieJar(unsafe=True)) as http:
            yield LiveArena(app, server, config, renderer.spec, camera_url, http)
    finally:
        await server.close()


@contextlib.asynccontextmanager
async def live_arena(
    tmp_path: Path,
    database_url: str,
    robots: int = 2,
    tables: Mapping[str, Any] | None = None,
    frame: str = "origin_marker",
) -> AsyncIterator[LiveArena]:
    """Standing robots seen by a 1080p camera over MJPEG; robot gateway on free loopback ports."""
    renderer = SceneRenderer(benchmark_spec(robots=robots, standing=robots))
    camera = IpWebcamSim([renderer.encode(renderer.render(0.0))], fps=15)
    await camera.start()
    try:
        async with arena_server(
            tmp_path,
            database_url,
            renderer,
            f"{camera.url}/video",
            ports=robots + 1,
            tables=tables,
            frame=frame,
        ) as arena:
            yield arena
    finally:
        await camera.stop()
