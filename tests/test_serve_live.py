"""The whole server live: an IP Webcam stream of a synthetic arena and a TCP robot, end to end."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import pytest
from aiohttp import ClientSession
from aiohttp.test_utils import TestServer

from arena.app import build_app
from arena.config import load_config
from arena.services.robots import ROBOTS
from arena.sim.ipwebcam import IpWebcamSim
from arena.sim.scenario import arena_toml, benchmark_spec
from arena.sim.scene import SceneRenderer
from robot_clients.sim.robot import SimRobot
from tests.robots_kit import free_port_block

pytestmark = pytest.mark.slow


async def poll(url: str, predicate, timeout_s: float = 20.0) -> dict:
    """GET `url` until `predicate(json)` holds; return that document."""
    async with ClientSession() as http:
        deadline = asyncio.get_running_loop().time() + timeout_s
        while True:
            async with http.get(url) as response:
                body = await response.json()
            if predicate(body):
                return body
            if asyncio.get_running_loop().time() > deadline:
                raise AssertionError(f"timed out; last answer: {body}")
            await asyncio.sleep(0.1)


async def test_camera_poses_fuse_with_robot_odometry(pg_database: str, tmp_path: Path) -> None:
    spec = benchmark_spec(robots=2, standing=2)
    renderer = SceneRenderer(spec)
    frames = [renderer.encode(renderer.render(0.0)) for _ in range(2)]
    camera = IpWebcamSim(frames, fps=15)
    await camera.start()
    renderer.model.save(tmp_path / "calibration.yaml")
    base = free_port_block(4)
    (tmp_path / "arena.toml").write_text(
        arena_toml(spec, "calibration.yaml", f"{camera.url}/video")
        + f"\n[server]\ndata_dir = 'data'\n[gateway]\nhost = '127.0.0.1'\nmain_port = {base}\n"
        f"pool_ports = [{base + 1}, {base + 3}]\n"
    )
    config = load_config(tmp_path / "arena.toml")
    app = build_app(config, database_url=pg_database)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    robot = SimRobot("r1", "127.0.0.1", base, seed=1)
    try:
        cams = await poll(
            str(server.make_url("/api/cameras")),
            lambda b: (b["cameras"][0]["stats"] or {}).get("origin_locked"),
        )
        assert cams["cameras"][0]["stats"]["status"] == "ok"

        def located(body: dict) -> bool:
            return all(r["pose"] and not r["pose"]["stale"] for r in body["robots"])

        robots = await poll(str(server.make_url("/api/robots")), located)
        for entry, truth in zip(robots["robots"], spec.robots, strict=True):
            pose = entry["pose"]["pose"]
            assert math.hypot(pose["x"] - truth.start.x, pose["y"] - truth.start.y) < 0.005
            assert abs(math.remainder(pose["yaw"] - truth.start.yaw, math.tau)) < math.radians(0.5)

        # The robot joins over TCP; its odometry now fuses with the camera.
        robot.start()
        await asyncio.wait_for(robot.connected.wait(), 10)
        fused = await poll(
            str(server.make_url("/api/robots")),
            lambda b: (
                b["robots"][0]["pose"]["source"] == "fused"
                and (b["robots"][0]["link"] or {}).get("connected")
            ),
        )
        assert fused["robots"][1]["pose"]["source"] == "camera"  # r2 has no link: camera only
        assert app[ROBOTS].gateway.drive("r1", 2.0, 2.0) is not None
        for _ in range(50):
            if robot.wheels != (0.0, 0.0):
                break
            await asyncio.sleep(0.02)
        assert robot.wheels == (2.0, 2.0)
    finally:
        await robot.close()
        await server.close()
        await camera.stop()
