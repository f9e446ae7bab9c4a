"""Hostile benchmark: each attack of issue 9 against a real `arena serve` on loopback; prints JSON.

The server runs as a child process (embedded PostgreSQL, a synthetic IP Webcam camera, the robot
gateway), its log going to a file. Every attack runs for a fixed time from 127.0.0.2 and other
loopback addresses while, from 127.0.0.1,
- a prober process asks `/health` every 50 ms (its own process, so the attacker's CPU in this
  one does not count as server latency): p99 and failures;
- a real robot (the simulated EV3 client, with its token) joins;
- a browser-like Socket.IO client (polling, then websocket upgrade) connects to `/state` and gets
  its snapshot.
Per attack: health p99 and whether it stayed under 100 ms with no failure, the server's RSS
before and after, the log bytes written, whether the robot and the browser got in, and what
the attack itself achieved. Every loop is bounded by the attack's duration.

    .venv/bin/python -m bench.hostile [--duration 5]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import re
import resource
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import AsyncIterator
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import socketio  # noqa: E402

from arena.sim.ipwebcam.server import IpWebcamSim  # noqa: E402
from arena.sim.overhead.scenario import arena_toml, benchmark_spec  # noqa: E402
from arena.sim.overhead.scene import SceneRenderer  # noqa: E402
from arena.sim.ports import free_port_block  # noqa: E402
from arena_robot_clients.sim import SimRobot  # noqa: E402
from bench.hostile_attacks import ATTACKS, PASSWORD, TOKEN  # noqa: E402

# ----- the server ---------------------------------------------------------------------------


class Server:
    """`arena serve` in a child process with its log in a file."""

    def __init__(self, folder: Path, repo: Path = REPO) -> None:
        """Write the config for a small synthetic arena; nothing runs yet (`repo`: the checkout
        the server runs from)."""
        self.folder = folder
        self.repo = repo
        self.http_port = _free_port()
        self.gateway = free_port_block(4)
        self.log = folder / "server.log"
        self.process: subprocess.Popen | None = None

    def write_config(self, camera_url: str, renderer: SceneRenderer, spec) -> None:
        """arena.toml: the scene's robots (r1 with a token), gateway and operator."""
        renderer.model.save(self.folder / "calibration.yaml")
        text = arena_toml(spec, "calibration.yaml", camera_url)
        text = text.replace('name = "r1"\n', f'name = "r1"\ntoken = "{TOKEN}"\n', 1)
        text += (
            f"\n[gateway]\nhost = '127.0.0.1'\nmain_port = {self.gateway}\n"
            f"pool_ports = [{self.gateway + 1}, {self.gateway + 3}]\n"
            f"[operator]\npassword = '{PASSWORD}'\n"
        )
        (self.folder / "arena.toml").write_text(text)

    @property
    def url(self) -> str:
        """Base URL."""
        return f"http://127.0.0.1:{self.http_port}"

    def start(self) -> None:
        """Start and wait for /health."""
        env = {k: v for k, v in os.environ.items() if k != "ARENA_DATABASE_URL"}
        with self.log.open("wb") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "arena", "serve", "--config", str(self.folder / "arena.toml"),
                 "--port", str(self.http_port), "--data-dir", str(self.folder / "data")],
                cwd=self.repo, env=env, stdout=log, stderr=subprocess.STDOUT,
            )  # fmt: skip
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"arena serve exited: {self.log.read_text()[-2000:]}")
            try:
                with urllib.request.urlopen(f"{self.url}/health", timeout=2) as response:
                    if json.loads(response.read())["database"] == "ok":
                        return
            except OSError:
                pass
            time.sleep(0.3)
        raise RuntimeError("arena serve did not come up")

    def rss_kb(self) -> int:
        """The server's resident memory."""
        assert self.process is not None
        status = Path(f"/proc/{self.process.pid}/status").read_text()
        return int(re.search(r"VmRSS:\s+(\d+)", status).group(1))

    def cpu_s(self) -> float:
        """CPU seconds (user + system) the server process has used so far."""
        assert self.process is not None
        fields = Path(f"/proc/{self.process.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def log_bytes(self) -> int:
        """Bytes the server has logged so far."""
        return self.log.stat().st_size

    def shutdown_phases(self) -> dict[str, float | None]:
        """From the log: seconds from "shutting down" to closing the store and to "stopped"."""
        times = {}
        for line in self.log.read_text(errors="replace").splitlines():
            for key, text in (("begin", "shutting down"), ("store", "closing the score store"),
                              ("end", "arena.cli.serve: stopped")):  # fmt: skip
                if text in line:
                    times[key] = (
                        time.mktime(time.strptime(line[:19], "%Y-%m-%d %H:%M:%S"))
                        + int(line[20:23]) / 1000
                    )
        begin = times.get("begin")
        return {
            "until_database_stop_s": None if begin is None or "store" not in times
            else round(times["store"] - begin, 3),
            "total_s": None if begin is None or "end" not in times else round(times["end"] - begin, 3),
        }  # fmt: skip

    def stop(self) -> tuple[int | None, float]:
        """SIGTERM; the exit code and how long it took."""
        assert self.process is not None
        started = time.monotonic()
        self.process.send_signal(signal.SIGTERM)
        try:
            code = self.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.process.kill()
            code = None
        return code, time.monotonic() - started


def _free_port() -> int:
    """A free loopback TCP port."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


# ----- observers ----------------------------------------------------------------------------


class Prober:
    """bench/hostile_probe.py in a child process: /health every 50 ms while an attack runs."""

    def __init__(self, url: str) -> None:
        """Start the prober and wait until it probes."""
        self._process = subprocess.Popen(
            [sys.executable, "-m", "bench.hostile_probe", url],
            cwd=REPO, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        assert self._process.stdout is not None
        ready = self._process.stdout.readline().strip()
        if ready != "ready":
            raise RuntimeError(f"the prober did not start: {ready!r}")

    def stop(self) -> list[float | None]:
        """Stop probing; every latency in seconds (None: the probe failed)."""
        out, _ = self._process.communicate(timeout=30)
        return json.loads(out)


async def robot_joins(server: Server) -> bool:
    """A real robot (sim EV3 client with its token) joins within 5 s."""
    robot = SimRobot("r1", "127.0.0.1", server.gateway, token=TOKEN)
    robot.start()
    try:
        await asyncio.wait_for(robot.connected.wait(), 5)
        return True
    except TimeoutError:
        return False
    finally:
        await robot.close()


async def browser_connects(server: Server) -> bool:
    """A Socket.IO client (polling, upgraded to websocket) gets its /state snapshot within 5 s."""
    client = socketio.AsyncClient(reconnection=False)
    got = asyncio.Event()
    client.on("snapshot", lambda data: got.set(), namespace="/state")
    try:
        await asyncio.wait_for(client.connect(server.url, namespaces=["/state"]), 5)
        await asyncio.wait_for(got.wait(), 5)
        return True
    except (TimeoutError, socketio.exceptions.ConnectionError):
        return False
    finally:
        with contextlib.suppress(Exception):
            await client.disconnect()


# ----- the run ------------------------------------------------------------------------------


def _p99_ms(latencies: list[float | None]) -> tuple[float | None, int]:
    """p99 of the answered probes in ms, and how many probes failed."""
    answered = sorted(v for v in latencies if v is not None)
    failed = len(latencies) - len(answered)
    if not answered:
        return None, failed
    q = statistics.quantiles(answered, n=100, method="inclusive") if len(answered) > 1 else answered
    return round((q[98] if len(answered) > 1 else answered[0]) * 1000, 1), failed


async def run_attack(server: Server, name: str, duration_s: float) -> dict:
    """One attack with the prober, the robot and the browser alongside."""
    rss_before, log_before, cpu_before = server.rss_kb(), server.log_bytes(), server.cpu_s()
    prober = await asyncio.to_thread(Prober, server.url)
    until = time.monotonic() + duration_s
    attack = asyncio.create_task(ATTACKS[name](server, until))
    await asyncio.sleep(min(1.0, duration_s / 3))  # the attack is under way
    robot_ok = await robot_joins(server) if name != "drive_storm" else None
    browser_ok = await browser_connects(server)
    outcome = await attack
    latencies = await asyncio.to_thread(prober.stop)
    await asyncio.sleep(0.5)
    p99, failed = _p99_ms(latencies)
    return {
        "health_p99_ms": p99,
        "health_failures": failed,
        "health_ok": p99 is not None and p99 < 100 and failed == 0,
        "rss_before_kb": rss_before,
        "rss_after_kb": server.rss_kb(),
        "log_bytes": server.log_bytes() - log_before,
        # The server's CPU over the attack: with the attacker on the same two cores, what the
        # server spent apart from what the machine was busy with.
        "server_cpu_s": round(server.cpu_s() - cpu_before, 2),
        "robot_joined": robot_ok,
        "browser_connected": browser_ok,
        "attack": outcome,
    }


@contextlib.asynccontextmanager
async def running_server(
    prefix: str, repo: Path = REPO, extra_toml: str = ""
) -> AsyncIterator[Server]:
    """A started `arena serve` from `repo` on a small synthetic arena (`extra_toml` appended to
    its arena.toml), its camera running; killed if still up at the end, its folder removed."""
    spec = benchmark_spec(robots=2, standing=2, width=960, height=540, focal_px=700.0)
    renderer = SceneRenderer(spec)
    camera = IpWebcamSim([renderer.encode(renderer.render(0.0))], fps=10)
    await camera.start()
    folder = Path(tempfile.mkdtemp(prefix=prefix))
    os.chmod(folder, 0o755)  # the embedded PostgreSQL may run as another user
    server = Server(folder, repo)
    server.write_config(f"{camera.url}/video", renderer, spec)
    config = folder / "arena.toml"
    config.write_text(config.read_text() + extra_toml)
    try:
        await asyncio.to_thread(server.start)
        yield server
    finally:
        if server.process is not None and server.process.poll() is None:
            server.process.kill()
        await camera.stop()
        shutil.rmtree(folder, ignore_errors=True)


async def bench(duration_s: float, only: list[str] | None) -> dict:
    """Start the arena, run every attack in turn, stop it."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    with contextlib.suppress(ValueError, OSError):
        resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))
    async with running_server("arena-hostile-") as server:
        baseline = await run_attack_baseline(server, duration_s)
        attacks = {}
        for name in only or list(ATTACKS):
            attacks[name] = await run_attack(server, name, duration_s)
        code, stop_s = await asyncio.to_thread(server.stop)
        phases = server.shutdown_phases()
    return {
        "duration_s": duration_s,
        "baseline": baseline,
        "attacks": attacks,
        "all_health_ok": all(a["health_ok"] for a in attacks.values()),
        "all_robot_joined": all(a["robot_joined"] is not False for a in attacks.values()),
        "all_browser_connected": all(a["browser_connected"] for a in attacks.values()),
        "shutdown_s": round(stop_s, 2),
        # Closing HTTP, Socket.IO and the gateway, then the embedded PostgreSQL (pg_ctl stop).
        "shutdown_phases": phases,
        "exit_code": code,
        "open_file_limit": {"soft": soft, "hard": hard},
    }


async def run_attack_baseline(server: Server, duration_s: float) -> dict:
    """The same measurements with no attack (the noise floor of this machine right now)."""

    async def nothing(server: Server, until: float) -> dict:
        """No attack."""
        await asyncio.sleep(max(0.0, until - time.monotonic()))
        return {}

    ATTACKS["baseline"] = nothing
    try:
        return await run_attack(server, "baseline", duration_s)
    finally:
        del ATTACKS["baseline"]


def main() -> None:
    """Parse arguments, run, print the JSON on the last line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0, help="seconds per attack")
    parser.add_argument("--only", nargs="*", choices=sorted(ATTACKS), help="run just these")
    args = parser.parse_args()
    print(json.dumps(asyncio.run(bench(args.duration, args.only))))


if __name__ == "__main__":
    main()
