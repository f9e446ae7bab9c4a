"""The whole server live: an IP Webcam stream of a synthetic arena and a TCP robot, end to end."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import pytest

from arena.app.keys import ROBOTS
from arena_robot_clients.sim.robot import SimRobot
from tests.live_kit import LiveArena, live_arena
from tests.polling import eventually

pytestmark = pytest.mark.slow


async def test_camera_poses_fuse_with_robot_odometry(pg_database: str, tmp_path: Path) -> None:
    async with live_arena(tmp_path, pg_database) as arena:
        robot = SimRobot("r1", "127.0.0.1", arena.main_port, seed=1)
        try:
            await _check_fusion(arena, robot)
        finally:
            await robot.close()


async def _check_fusion(arena: LiveArena, robot: SimRobot) -> None:
    """Camera poses first; then the robot joins and its odometry fuses with them."""
    app, spec = arena.app, arena.spec
    cams = await arena.poll(
        "/api/cameras",
        lambda b: (b["cameras"][0]["stats"] or {}).get("origin_locked"),
    )
    assert cams["cameras"][0]["stats"]["status"] == "ok"
    assert cams["cameras"][0]["stats"]["detail"] == ""

    def located(body: dict) -> bool:
        return all(r["pose"] and not r["pose"]["stale"] for r in body["robots"])

    robots = await arena.poll("/api/robots", located)
    for entry, truth in zip(robots["robots"], spec.robots, strict=True):
        pose = entry["pose"]["pose"]
        assert math.hypot(pose["x"] - truth.start.x, pose["y"] - truth.start.y) < 0.005
        assert abs(math.remainder(pose["yaw"] - truth.start.yaw, math.tau)) < math.radians(0.5)

    # The robot joins over TCP; its odometry now fuses with the camera.
    robot.start()
    await asyncio.wait_for(robot.connected.wait(), 10)
    fused = await arena.poll(
        "/api/robots",
        lambda b: (
            b["robots"][0]["pose"]["source"] == "fused"
            and (b["robots"][0]["link"] or {}).get("connected")
        ),
    )
    assert fused["robots"][1]["pose"]["source"] == "camera"  # r2 has no link: camera only
    assert app[ROBOTS].gateway.drive("r1", 2.0, 2.0) is not None
    await eventually(lambda: robot.wheels == (2.0, 2.0), timeout_s=20)
