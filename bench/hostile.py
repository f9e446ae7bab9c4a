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
import multiprocessing
import os
import re
import resource
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Awaitable, Callable
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import socketio  # noqa: E402
from aiohttp import ClientSession  # noqa: E402

from arena.sim.ipwebcam import IpWebcamSim  # noqa: E402
from arena.sim.ports import free_port_block  # noqa: E402
from arena.sim.scenario import arena_toml, benchmark_spec  # noqa: E402
from arena.sim.scene import SceneRenderer  # noqa: E402
from robot_clients.sim import SimRobot  # noqa: E402
from tests.raw_ws import frame, raw_socketio  # noqa: E402

PASSWORD = "hostile-bench-operator"
TOKEN = "hostile-bench-token"
ATTACKER = "127.0.0.2"


# ----- the server ---------------------------------------------------------------------------


class Server:
    """`arena serve` in a child process with its log in a file."""

    def __init__(self, folder: Path) -> None:
        """Write the config for a small synthetic arena; nothing runs yet."""
        self.folder = folder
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
                cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT,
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

    def log_bytes(self) -> int:
        """Bytes the server has logged so far."""
        return self.log.stat().st_size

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


def _probe(url: str, stop, results) -> None:
    """Child process: GET /health every 50 ms until `stop` is set; put the latencies (or None)."""
    import http.client

    latencies: list[float | None] = []
    host, port = url.removeprefix("http://").split(":")
    while not stop.is_set():
        started = time.perf_counter()
        try:
            conn = http.client.HTTPConnection(host, int(port), timeout=2)
            conn.request("GET", "/health")
            ok = conn.getresponse().status == 200
            conn.close()
            latencies.append(time.perf_counter() - started if ok else None)
        except OSError:
            latencies.append(None)
        time.sleep(max(0.0, 0.05 - (time.perf_counter() - started)))
    results.put(latencies)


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


# ----- attacks: each runs until `until` and returns what it achieved ----------------------


async def _open(address: str, port: int) -> tuple[asyncio.StreamReader, asyncio.StreamWriter]:
    """A TCP connection from a loopback `address`."""
    return await asyncio.open_connection("127.0.0.1", port, local_addr=(address, 0))


async def _hold(address: str, port: int, until: float, send: bytes = b"") -> int:
    """Keep one connection open (reopening it when cut) until `until`; how often it was cut."""
    cuts = 0
    while time.monotonic() < until:
        try:
            reader, writer = await _open(address, port)
        except OSError:
            await asyncio.sleep(0.05)
            continue
        if send:
            writer.write(send)
        with contextlib.suppress(TimeoutError, ConnectionError):
            async with asyncio.timeout(max(0.01, until - time.monotonic())):
                while await reader.read(65536):
                    pass
                cuts += 1
        writer.close()
        await asyncio.sleep(0.01)
    return cuts


async def idle_gateway_flood(server: Server, until: float) -> dict:
    """64 idle connections to the robot main port, reopened when cut."""
    cuts = await asyncio.gather(*(_hold(ATTACKER, server.gateway, until) for _ in range(64)))
    return {"connections_cut": sum(cuts)}


async def impostor(server: Server, until: float) -> dict:
    """hello as r1 without the token, and claims of every pool port, over and over."""
    welcomed = attempts = 0
    while time.monotonic() < until:
        for port in range(server.gateway, server.gateway + 4):
            attempts += 1
            with contextlib.suppress(OSError, TimeoutError):
                reader, writer = await _open(ATTACKER, port)
                writer.write(b'{"type": "hello", "robot": "r1", "protocol": 1, "session": "x"}\n')
                async with asyncio.timeout(1):
                    line = await reader.readline()
                writer.close()
                if b'"assign"' in line or b'"welcome"' in line:
                    welcomed += 1
    return {"attempts": attempts, "welcomed": welcomed}


async def drive_storm(server: Server, until: float) -> dict:
    """One browser sends drive events for r1 as fast as it can (100,000 at most)."""
    robot = SimRobot("r1", "127.0.0.1", server.gateway, token=TOKEN, keep_commands=True)
    robot.start()
    client = socketio.AsyncClient(reconnection=False)
    sent = 0
    try:
        await asyncio.wait_for(robot.connected.wait(), 5)
        await client.connect(server.url, namespaces=["/control"], transports=["websocket"])
        started = time.monotonic()
        while sent < 100_000 and time.monotonic() < until:
            await client.emit(
                "drive", {"robot": "r1", "left": 1.0, "right": sent * 1e-5}, namespace="/control"
            )
            sent += 1
        storm_s = time.monotonic() - started
        last = sent - 1
        drained_at = None
        while time.monotonic() < until + 3:
            commands = robot.commands or []
            if commands and abs(commands[-1].right - last * 1e-5) < 1e-9:
                drained_at = time.monotonic()
                break
            await asyncio.sleep(0.01)
        received = len(robot.commands or [])
        return {
            "events": sent,
            "commands_at_robot": received,
            "per_s": round(received / max(storm_s, 1e-3), 1),
            "latest_arrived_s_after": None if drained_at is None else round(drained_at - started - storm_s, 3),
        }  # fmt: skip
    finally:
        with contextlib.suppress(Exception):
            await client.disconnect()
        await robot.close()


async def dns_rebinding(server: Server, until: float) -> dict:
    """Requests and Socket.IO connects naming the attacker's host."""
    headers = {"Host": f"attacker.example:{server.http_port}", "Origin": "http://attacker.example"}
    accepted = tries = 0
    async with ClientSession() as http:
        while time.monotonic() < until:
            tries += 1
            async with http.get(f"{server.url}/api/robots", headers=headers) as response:
                accepted += response.status == 200
            client = socketio.AsyncClient(reconnection=False)
            try:
                await client.connect(
                    server.url, namespaces=["/control"], transports=["websocket"], headers=headers
                )
                accepted += 1
                await client.disconnect()
            except socketio.exceptions.ConnectionError:
                pass
    return {"tries": tries, "accepted": accepted}


async def cross_site_refresh(server: Server, until: float) -> dict:
    """Form posts of the camera refresh with a foreign Origin, 50 a second."""
    accepted = tries = 0
    async with ClientSession() as http:
        while time.monotonic() < until:
            tries += 1
            async with http.post(
                f"{server.url}/api/cameras/top/refresh",
                data={"x": "1"},
                headers={"Origin": "http://attacker.example"},
            ) as response:
                accepted += response.status == 202
            await asyncio.sleep(0.02)
    return {"tries": tries, "accepted": accepted}


async def half_open_http(server: Server, until: float) -> dict:
    """2000 connections that send nothing or half a request line, from four addresses."""
    tasks = [
        _hold(f"127.0.0.{2 + i % 4}", server.http_port, until, b"GET / HTTP/1.1\r\n" if i % 2 else b"")
        for i in range(2000)
    ]  # fmt: skip
    cuts = await asyncio.gather(*tasks)
    return {"connections": 2000, "cut": sum(cuts)}


async def slow_bodies(server: Server, until: float) -> dict:
    """Socket.IO polling POSTs that declare 2 MB or 500 kB and send nothing, 200 at a time."""
    async with (
        ClientSession() as http,
        http.get(f"{server.url}/socket.io/?EIO=4&transport=polling") as r,
    ):
        sid = json.loads((await r.text())[1:])["sid"]  # fmt: skip
    answered = sent = 0

    async def one(i: int) -> None:
        """One never-finished POST; counts whether it was answered before the end."""
        nonlocal answered, sent
        while time.monotonic() < until:
            try:
                reader, writer = await _open(f"127.0.0.{2 + i % 4}", server.http_port)
            except OSError:
                await asyncio.sleep(0.05)
                continue
            length = 2_000_000 if i % 2 else 500_000
            writer.write(
                f"POST /socket.io/?EIO=4&transport=polling&sid={sid} HTTP/1.1\r\nHost: "
                f"127.0.0.1\r\nContent-Type: text/plain\r\nContent-Length: {length}\r\n\r\n4".encode()
            )
            sent += 1
            with contextlib.suppress(TimeoutError, ConnectionError):
                async with asyncio.timeout(max(0.01, until - time.monotonic())):
                    if await reader.read(100):
                        answered += 1
            writer.close()

    await asyncio.gather(*(one(i) for i in range(200)))
    return {"requests": sent, "answered": answered}


async def many_idle_connections(server: Server, until: float) -> dict:
    """Up to 20,000 idle connections from 40 addresses (each connection held until cut)."""
    opened = refused = 0
    writers = []
    try:
        for i in range(20_000):
            if time.monotonic() > until:
                break
            try:
                _, writer = await _open(f"127.0.{1 + i % 40}.9", server.http_port)
                writers.append(writer)
                opened += 1
            except OSError:
                refused += 1
            if i % 200 == 0:
                await asyncio.sleep(0)
        await asyncio.sleep(max(0.0, until - time.monotonic()))
    finally:
        for writer in writers:
            writer.close()
    return {"opened": opened, "refused_at_connect": refused}


async def malformed_socketio(server: Server, until: float) -> dict:
    """20,000 undecodable Socket.IO packets, reconnecting whenever the server drops the socket."""
    packets = drops = 0
    while packets < 20_000 and time.monotonic() < until:
        try:
            reader, writer = await raw_socketio(server.http_port, ATTACKER)
        except (OSError, asyncio.IncompleteReadError):
            await asyncio.sleep(0.05)
            continue
        writer.write(frame("40/control,"))
        try:
            for _ in range(100):
                writer.write(frame("49not-a-packet"))
                packets += 1
            await writer.drain()
            async with asyncio.timeout(2):
                while await reader.read(65536):
                    pass
            drops += 1
        except (ConnectionError, TimeoutError):
            drops += 1
        writer.close()
    return {"packets": packets, "dropped": drops}


async def state_not_reading(server: Server, until: float) -> dict:
    """50 /state clients that stop reading next to 20 that read; how long the server keeps them."""
    stalled = []
    for _ in range(50):
        reader, writer = await raw_socketio(server.http_port, ATTACKER, rcvbuf=4096)
        writer.write(frame("40/state,"))
        stalled.append((reader, writer, time.monotonic()))
    readers = []
    for _ in range(20):
        client = socketio.AsyncClient(reconnection=False)
        await client.connect(server.url, namespaces=["/state"], transports=["websocket"])
        readers.append(client)
    closed_after = []
    for reader, writer, started in stalled:
        await asyncio.sleep(0)
        with contextlib.suppress(TimeoutError, ConnectionError):
            async with asyncio.timeout(max(0.01, until + 5 - time.monotonic())):
                # Reads nothing for a while (the kernel buffer fills), then drains to see the end.
                await asyncio.sleep(max(0.0, started + 1.0 - time.monotonic()))
                while await reader.read(65536):
                    pass
                closed_after.append(time.monotonic() - started)
        writer.close()
    still_reading = sum(c.connected for c in readers)
    for client in readers:
        with contextlib.suppress(Exception):
            await client.disconnect()
    return {
        "stalled": 50,
        "closed": len(closed_after),
        "closed_after_s_max": round(max(closed_after), 2) if closed_after else None,
        "readers_still_connected": still_reading,
    }


async def gateway_garbage(server: Server, until: float) -> dict:
    """Garbage first lines on every gateway port from 16 connections at a time (a log flood)."""

    async def one() -> int:
        """Send garbage until the end; how many lines."""
        lines = 0
        while time.monotonic() < until:
            with contextlib.suppress(OSError, TimeoutError, ConnectionError):
                port = server.gateway + lines % 4
                reader, writer = await _open(ATTACKER, port)
                writer.write(b"\xff garbage " * 10 + b"\n")
                lines += 1
                async with asyncio.timeout(1):
                    await reader.read(1000)
                writer.close()
        return lines

    return {"lines": sum(await asyncio.gather(*(one() for _ in range(16))))}


ATTACKS: dict[str, Callable[[Server, float], Awaitable[dict]]] = {
    "idle_gateway_flood": idle_gateway_flood,
    "impostor": impostor,
    "drive_storm": drive_storm,
    "dns_rebinding": dns_rebinding,
    "cross_site_refresh": cross_site_refresh,
    "half_open_http": half_open_http,
    "slow_bodies": slow_bodies,
    "many_idle_connections": many_idle_connections,
    "malformed_socketio": malformed_socketio,
    "state_not_reading": state_not_reading,
    "gateway_garbage": gateway_garbage,
}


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
    ctx = multiprocessing.get_context("spawn")
    stop, results = ctx.Event(), ctx.Queue()
    prober = ctx.Process(target=_probe, args=(server.url, stop, results), daemon=True)
    rss_before, log_before = server.rss_kb(), server.log_bytes()
    prober.start()
    until = time.monotonic() + duration_s
    attack = asyncio.create_task(ATTACKS[name](server, until))
    await asyncio.sleep(min(1.0, duration_s / 3))  # the attack is under way
    robot_ok = await robot_joins(server) if name != "drive_storm" else None
    browser_ok = await browser_connects(server)
    outcome = await attack
    stop.set()
    latencies = await asyncio.to_thread(results.get, True, 30)
    prober.join(5)
    await asyncio.sleep(0.5)
    p99, failed = _p99_ms(latencies)
    return {
        "health_p99_ms": p99,
        "health_failures": failed,
        "health_ok": p99 is not None and p99 < 100 and failed == 0,
        "rss_before_kb": rss_before,
        "rss_after_kb": server.rss_kb(),
        "log_bytes": server.log_bytes() - log_before,
        "robot_joined": robot_ok,
        "browser_connected": browser_ok,
        "attack": outcome,
    }


async def bench(duration_s: float, only: list[str] | None) -> dict:
    """Start the arena, run every attack in turn, stop it."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    with contextlib.suppress(ValueError, OSError):
        resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))
    spec = benchmark_spec(robots=2, standing=2, width=960, height=540, focal_px=700.0)
    renderer = SceneRenderer(spec)
    camera = IpWebcamSim([renderer.encode(renderer.render(0.0))], fps=10)
    await camera.start()
    folder = Path(tempfile.mkdtemp(prefix="arena-hostile-"))
    os.chmod(folder, 0o755)  # the embedded PostgreSQL may run as another user
    server = Server(folder)
    server.write_config(f"{camera.url}/video", renderer, spec)
    try:
        await asyncio.to_thread(server.start)
        baseline = await run_attack_baseline(server, duration_s)
        attacks = {}
        for name in only or list(ATTACKS):
            attacks[name] = await run_attack(server, name, duration_s)
        code, stop_s = await asyncio.to_thread(server.stop)
    finally:
        if server.process is not None and server.process.poll() is None:
            server.process.kill()
        await camera.stop()
    return {
        "duration_s": duration_s,
        "baseline": baseline,
        "attacks": attacks,
        "all_health_ok": all(a["health_ok"] for a in attacks.values()),
        "all_robot_joined": all(a["robot_joined"] is not False for a in attacks.values()),
        "all_browser_connected": all(a["browser_connected"] for a in attacks.values()),
        "shutdown_s": round(stop_s, 2),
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
