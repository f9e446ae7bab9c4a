"""`arena demo`: the live simulated arena against the real server, in-process and as a command."""

from __future__ import annotations

import asyncio
import math
import shutil
import sys
from pathlib import Path

import aiohttp
import asyncpg
import cv2
import numpy as np
import pytest
from pydroid_ipcam import PyDroidIPCam

from arena.app.keys import BUS
from arena.bus import CAMERA_POSES
from arena.cli.demo_run import running_demo
from arena.model.dictionaries import get_dictionary
from arena.model.types import CameraPose, wrap_angle
from arena.sim.demo.live import DemoOptions
from arena.sim.ports import free_port_block
from arena.store.cluster import EmbeddedPostgres
from tests.demo_kit import located_error
from tests.live_kit import SLOW_BROWSER_S
from tests.pg import make_temp_root

pytestmark = pytest.mark.slow


@pytest.mark.timeout(300)
async def test_headless_bot_game_is_located_within_a_centimetre_and_lands_in_postgres(
    tmp_path: Path, pg_database: str
) -> None:
    options = DemoOptions(
        robots=2,
        bots=2,
        headless=True,
        port=free_port_block(1),
        data_dir=tmp_path,
        database_url=pg_database,
        silent_client_s=SLOW_BROWSER_S,  # the bots' browsers, starved on a loaded machine
    )
    located: list[CameraPose] = []
    games: list[dict] = []
    async with running_demo(options) as demo, aiohttp.ClientSession() as http:
        sim, app, team = demo.sim, demo.app, demo.bots
        assert team is not None
        assert sim.config.hub.silent_client_s == SLOW_BROWSER_S  # DemoOptions wrote it
        unsubscribe = app[BUS].subscribe(CAMERA_POSES, located.append)
        starts = {r.name: r.pose for r in sim.robots}
        travelled = dict.fromkeys(starts, 0.0)
        turned = dict.fromkeys(starts, 0.0)
        last = dict(starts)
        async with asyncio.timeout(240):  # a game lasts about a minute; a busy machine: longer
            while team.games_over < 1:  # a bot saw its game end
                await asyncio.sleep(0.25)
                async with http.get(f"{sim.base_url}/api/game") as response:
                    if response.status == 200:
                        games.append(await response.json())
                for r in sim.robots:
                    travelled[r.name] += math.hypot(
                        r.pose.x - last[r.name].x, r.pose.y - last[r.name].y
                    )
                    turned[r.name] += abs(wrap_angle(r.pose.yaw - last[r.name].yaw))
                    last[r.name] = r.pose
        unsubscribe()
        truth = list(sim.renderer.truth)
    assert any(g["state"] == "running" for g in games)  # a game started by itself
    # The bots drove the robots (they mostly turn toward zombies and shoot, and back away).
    assert all(travelled[n] > 0.05 and turned[n] > 1.5 for n in starts), (travelled, turned)
    assert max(sum(p["kills"] for p in g["players"]) for g in games) > 0  # zombies died
    by_robot = {name: [p for p in located if p.robot == name] for name in starts}
    assert all(len(poses) > 25 for poses in by_robot.values()), {
        n: len(p) for n, p in by_robot.items()
    }
    recent = [p for p in located if p.t >= truth[0][0] + 1.0]  # the frames still remembered
    errors = [e[0] for p in recent if (e := located_error(p, truth)) is not None]
    assert len(errors) > 0.95 * len(recent) > 0
    assert float(np.percentile(errors, 99)) < 0.01, float(np.percentile(errors, 99))
    ended = {g["game_id"] for g in games}
    conn = await asyncpg.connect(pg_database)
    try:
        rows = await conn.fetch("SELECT id::text, players, robots FROM games")
    finally:
        await conn.close()
    assert rows and {r["id"] for r in rows} <= ended
    assert all(r["players"] == 2 and sorted(r["robots"]) == ["robot1", "robot2"] for r in rows)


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


def _alive(pids: set[int]) -> set[int]:
    """Those of `pids` that still run."""
    return {pid for pid in pids if Path(f"/proc/{pid}").exists()}


def _children_of(pid: int) -> set[int]:
    """Pids of the live processes whose parent is `pid`."""
    children = set()
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                stat = (proc / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                children.add(int(proc.name))
    return children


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
        sys.executable, "-m", "arena", "demo", "--headless", "--bots", "2", "--duration", "60",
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
        children = _children_of(proc.pid)  # worker processes, if any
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
            states = set()
            for _ in range(100):  # the bots' game starts by itself
                async with session.get(f"http://127.0.0.1:{port}/api/game") as response:
                    if response.status == 200:
                        states.add((await response.json())["state"])
                if "running" in states:
                    break
                await asyncio.sleep(0.2)
            assert "running" in states, states
        async with asyncio.timeout(90):  # the duration ends it
            rest = (await proc.stdout.read()).decode()
            assert await proc.wait() == 0, rest
    finally:
        if proc.returncode is None:
            proc.kill()
            await proc.wait()
    assert password not in rest  # printed once, never logged
    assert "Traceback" not in rest and " ERROR " not in rest, rest
    assert not (servers & _processes_mentioning(str(data_dir)))  # no orphan PostgreSQL
    assert not _alive(children)  # none left behind
    cluster = EmbeddedPostgres(data_dir / "postgres")  # the game the bots finished was stored
    await cluster.start()
    try:
        conn = await asyncpg.connect(cluster.dsn())
        try:
            assert await conn.fetchval("SELECT count(*) FROM games WHERE players = 2") >= 1
        finally:
            await conn.close()
    finally:
        await cluster.stop()
    shutil.rmtree(root, ignore_errors=True)
