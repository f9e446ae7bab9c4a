"""`arena demo`: the live simulated arena against the real server, in-process and as a command."""

from __future__ import annotations

import asyncio
import math
import shutil
import sys
import time
from pathlib import Path

import aiohttp
import cv2
import numpy as np
import pytest
from pydroid_ipcam import PyDroidIPCam

from arena.bus import CAMERA_POSES
from arena.cli.demo_run import running_demo
from arena.keys import BUS, ROBOTS
from arena.model.dictionaries import get_dictionary
from arena.model.types import CameraPose
from arena.sim.demo import DemoOptions
from arena.sim.ports import free_port_block
from tests.demo_kit import located_error
from tests.pg import make_temp_root

pytestmark = pytest.mark.slow


async def _drive_in_arcs(app: object, names: list[str], seconds: float) -> None:
    """Each robot drives a different arc, changing every 1.5 s, at 10 Hz."""
    gateway = app[ROBOTS].gateway  # type: ignore[index]
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        phase = int((end - time.monotonic()) / 1.5) % 2
        for i, name in enumerate(names):
            turn = (1.5 + i) * (1 if phase else -1)
            gateway.drive(name, 6.0 - turn, 6.0 + turn, ttl_s=0.3)
        await asyncio.sleep(0.1)


@pytest.mark.timeout(120)
async def test_demo_locates_every_moving_robot_within_a_centimetre(
    tmp_path: Path, pg_database: str
) -> None:
    options = DemoOptions(
        robots=2, port=free_port_block(1), data_dir=tmp_path, database_url=pg_database
    )
    located: list[CameraPose] = []
    async with running_demo(options) as demo:
        sim, app = demo.sim, demo.app
        unsubscribe = app[BUS].subscribe(CAMERA_POSES, located.append)
        starts = {r.name: r.pose for r in sim.robots}
        await asyncio.wait_for(
            asyncio.gather(*(r.connected.wait() for r in sim.robots)), timeout=10
        )
        await _drive_in_arcs(app, list(starts), 8.0)
        unsubscribe()
        truth = list(sim.renderer.truth)
        moved = {
            r.name: math.hypot(r.pose.x - starts[r.name].x, r.pose.y - starts[r.name].y)
            for r in sim.robots
        }
    assert all(d > 0.2 for d in moved.values()), moved  # the robots obeyed the drive commands
    by_robot = {name: [p for p in located if p.robot == name] for name in starts}
    assert all(len(poses) > 25 for poses in by_robot.values()), {  # a busy machine: a few Hz
        n: len(p) for n, p in by_robot.items()
    }
    errors = [e[0] for p in located if (e := located_error(p, truth)) is not None]
    assert len(errors) > 0.95 * len(located)
    assert float(np.percentile(errors, 99)) < 0.01, float(np.percentile(errors, 99))


@pytest.mark.filterwarnings("ignore:code property is deprecated:DeprecationWarning")  # in pydroid
async def test_pydroid_ipcam_reads_the_live_overhead_camera(
    tmp_path: Path, pg_database: str
) -> None:
    options = DemoOptions(
        robots=1, port=free_port_block(1), data_dir=tmp_path, database_url=pg_database
    )
    async with running_demo(options) as demo, aiohttp.ClientSession() as session:
        cam = PyDroidIPCam(session, "127.0.0.1", demo.sim.overhead.port, ssl=False)
        await cam.update()
        assert cam.current_settings["video_size"] == "1920x1080"
        assert await cam.set_quality(60)
        async with session.get(cam.image_url) as response:  # /shot.jpg, rendered now
            assert response.status == 200
            data = await response.read()
        frame = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
        assert frame.shape == (1080, 1920)
        detector = cv2.aruco.ArucoDetector(get_dictionary("DICT_4X4_1000"))
        ids = detector.detectMarkers(frame)[1]
        assert sorted(ids.ravel().tolist()) == [10, 11]  # the origin marker and the robot's


def _processes_mentioning(text: str) -> set[int]:
    """Pids of the processes whose command line contains `text` (e.g. a data directory)."""
    pids = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmdline = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if text in cmdline:
            pids.add(int(proc.name))
    return pids


@pytest.mark.timeout(180)
async def test_arena_demo_command_runs_locates_and_leaves_nothing_behind() -> None:
    root = make_temp_root("arena-demo-")  # PostgreSQL's own user must reach its data directory
    data_dir, port = root / "data", free_port_block(1)
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "arena", "demo", "--duration", "40",
        "--port", str(port), "--data-dir", str(data_dir),
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT,
    )  # fmt: skip
    assert proc.stdout is not None
    lines: list[str] = []
    try:
        async with asyncio.timeout(60):
            while not lines or "Ctrl+C" not in lines[-1]:
                line = await proc.stdout.readline()
                assert line, "\n".join(lines)
                lines.append(line.decode().rstrip())
        printed = "\n".join(lines)
        for path in ("/", "/highscores", "/operator"):
            assert f"http://127.0.0.1:{port}{path}\n" in printed + "\n"
        password = next(ln.split()[-1] for ln in lines if "operator password:" in ln)
        assert len(password) >= 12
        servers = _processes_mentioning(str(data_dir))
        assert servers  # the embedded PostgreSQL runs in the demo's data directory
        async with aiohttp.ClientSession() as session:
            async with session.get(f"http://127.0.0.1:{port}/") as response:
                assert response.status == 200
            robots: list[dict] = []
            for _ in range(100):  # both robots connected and located by the overhead camera
                async with session.get(f"http://127.0.0.1:{port}/api/robots") as response:
                    robots = (await response.json())["robots"]
                if all(r["pose"] and r["link"] and r["link"]["connected"] for r in robots):
                    break
                await asyncio.sleep(0.2)
            assert [r["name"] for r in robots] == ["robot1", "robot2"]
            assert all(r["pose"] and r["link"]["connected"] for r in robots), robots
        async with asyncio.timeout(60):  # the duration ends it
            rest = (await proc.stdout.read()).decode()
            assert await proc.wait() == 0, rest
    finally:
        if proc.returncode is None:
            proc.kill()
            await proc.wait()
    assert password not in rest  # printed once, never logged
    assert "Traceback" not in rest and " ERROR " not in rest, rest
    assert not (servers & _processes_mentioning(str(data_dir)))  # no orphan PostgreSQL
    shutil.rmtree(root, ignore_errors=True)
