"""A live arena for tests: the real app fed by an IP Webcam simulator of a synthetic scene."""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path

from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.app import build_app
from arena.config import load_config
from arena.sim.ipwebcam import IpWebcamSim
from arena.sim.ports import free_port_block
from arena.sim.scenario import arena_toml, benchmark_spec
from arena.sim.scene import SceneSpec


@dataclass(frozen=True)
class LiveArena:
    """What a live-arena test works with."""

    app: web.Application
    server: TestServer
    camera: IpWebcamSim
    spec: SceneSpec
    main_port: int

    def url(self, path: str) -> str:
        """The server's URL for `path`."""
        return str(self.server.make_url(path))


@contextlib.asynccontextmanager
async def live_arena(
    tmp_path: Path, database_url: str, robots: int = 2
) -> AsyncIterator[LiveArena]:
    """Standing robots seen by a 1080p camera over MJPEG; robot gateway on free loopback ports."""
    from arena.sim.scene import SceneRenderer

    spec = benchmark_spec(robots=robots, standing=robots)
    renderer = SceneRenderer(spec)
    camera = IpWebcamSim([renderer.encode(renderer.render(0.0))], fps=15)
    await camera.start()
    renderer.model.save(tmp_path / "calibration.yaml")
    base = free_port_block(robots + 1)
    (tmp_path / "arena.toml").write_text(
        arena_toml(spec, "calibration.yaml", f"{camera.url}/video")
        + f"\n[server]\ndata_dir = 'data'\n[gateway]\nhost = '127.0.0.1'\nmain_port = {base}\n"
        f"pool_ports = [{base + 1}, {base + robots}]\n"
    )
    app = build_app(load_config(tmp_path / "arena.toml"), database_url=database_url)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    try:
        yield LiveArena(app, server, camera, spec, base)
    finally:
        await server.close()
        await camera.stop()
