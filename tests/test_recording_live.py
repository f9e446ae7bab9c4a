"""Recording the whole server: a camera and a driven TCP robot in, a finished MCAP file out."""

from __future__ import annotations

import asyncio
import base64
import math
from pathlib import Path

import pytest

from arena.app.keys import RECORDING, ROBOTS
from arena.recording.reader import iter_recording, recording_info
from arena_robot_clients.sim.robot import SimRobot
from tests.live_kit import live_arena
from tests.operator_kit import operator_cookie
from tests.polling import eventually

pytestmark = pytest.mark.slow


async def test_the_server_records_camera_poses_and_drive_commands_the_operator_can_download(
    pg_database: str, tmp_path: Path
) -> None:
    recording = {"recording": {"dir": "rec", "max_file_mb": 64, "camera_fps": 4}}
    async with live_arena(tmp_path, pg_database, tables=recording) as arena:
        robot = SimRobot("r1", "127.0.0.1", arena.main_port, seed=1)
        robot.start()
        try:
            await asyncio.wait_for(robot.connected.wait(), 20)
            robots = await arena.poll("/api/robots", lambda b: all(r["pose"] for r in b["robots"]))
            shown = {r["name"]: r["pose"]["pose"] for r in robots["robots"]}
            fleet = arena.app[ROBOTS].gateway
            await eventually(lambda: fleet.drive("r1", 1.5, -1.5, ttl_s=0.2) is not None)
            await eventually(lambda: robot.wheels == (1.5, -1.5), timeout_s=20)
            writer = arena.app[RECORDING]
            await eventually(lambda: writer.written > 20 and writer.flushes > 0, timeout_s=10)

            # the operator's list and download; nobody else's
            url = arena.url("/api/recordings")
            async with arena.http.get(url) as response:
                assert response.status == 403
            cookie = await operator_cookie(arena.url(""))
            async with arena.http.get(url, headers={"Cookie": cookie}) as response:
                listing = await response.json()
            assert listing["recording"] and listing["current"] == writer.current
            [entry] = listing["files"]
            async with arena.http.get(f"{url}/{entry['name']}", headers={"Cookie": cookie}) as r:
                assert r.status == 200
                assert r.headers["Content-Disposition"].startswith("attachment")
                downloaded = await r.read()
            (tmp_path / "downloaded.mcap").write_bytes(downloaded)
            # the file being written downloads as far as its last flushed chunk
            assert any(m.topic == "/poses" for m in iter_recording(tmp_path / "downloaded.mcap"))
            for bad in ("..%2Farena.toml", "arena.toml", "arena-20260101T000000Z.mcap"):
                async with arena.http.get(f"{url}/{bad}", headers={"Cookie": cookie}) as r:
                    assert r.status == 404, bad
            path = writer.directory / entry["name"]
        finally:
            await robot.close()
    # the app has stopped: the file is finished, its summary written
    info = recording_info(path)
    assert info.complete and info.topics.get("/poses", 0) > 10
    messages = list(iter_recording(path))
    poses = [m.data for m in messages if m.topic == "/poses"]
    assert {p["robot"] for p in poses} == {"r1", "r2"}
    for name, pose in shown.items():
        recorded = [p["pose"] for p in poses if p["robot"] == name]
        assert any(
            math.isclose(r["x"], pose["x"], abs_tol=1e-6)
            and math.isclose(r["y"], pose["y"], abs_tol=1e-6)
            for r in recorded
        ), name
    drives = [m.data for m in messages if m.topic == "/drive"]
    assert any(d["robot"] == "r1" and (d["left"], d["right"]) == (1.5, -1.5) for d in drives)
    times = [m.log_time_ns for m in messages]
    assert times == sorted(times)
    # the overhead camera's JPEGs as the camera sent them, at most camera_fps of them a second
    [topic] = {m.topic for m in messages if m.topic.startswith("/cameras/")}
    images = [m for m in messages if m.topic == topic]
    assert images and all(base64.b64decode(m.data["data"])[:2] == b"\xff\xd8" for m in images)
    seconds = (images[-1].log_time_ns - images[0].log_time_ns) / 1e9
    assert len(images) <= 4 * seconds + 1
