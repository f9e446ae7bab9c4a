"""Upload benchmark: the server's longest event-loop stall while the operator uploads a mission
file, a normal one and the probe's hostile workbook; prints JSON.

A real `arena serve` runs as a child process (embedded PostgreSQL, a synthetic IP Webcam camera,
two robots configured). While each upload is in flight, a thread of this process asks `/health`
every 20 ms on fresh connections; a request that arrives during a stall is answered when it ends,
so the slowest answer is the longest stall (to within the 20 ms). The uploads:
- `normal`: a valid 512 KiB CSV mission (accepted by every version);
- `hostile`: a workbook of a few kB whose sheet declares `A1:XFD100000` (100,000 rows of 16,384
  columns), which the server once parsed on its event loop, cell by cell.

`--repo DIR` runs the server from another checkout (its `arena` package first on the path, the
same virtualenv): the figures before a change and after it, on the same machine.

    .venv/bin/python -m bench.uploads [--repo DIR]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from arena.sim.ipwebcam.server import IpWebcamSim  # noqa: E402
from arena.sim.overhead.scenario import benchmark_spec  # noqa: E402
from arena.sim.overhead.scene import SceneRenderer  # noqa: E402
from bench.hostile import Server  # noqa: E402
from bench.hostile_attacks import PASSWORD  # noqa: E402
from tests.upload_kit import declaring, long_csv  # noqa: E402

PROBE_EVERY_S = 0.02
UPLOAD_TIMEOUT_S = 600.0


class CheckoutServer(Server):
    """bench.hostile's server, run from `repo`'s `arena` package."""

    def __init__(self, folder: Path, repo: Path | None) -> None:
        super().__init__(folder)
        self.repo = repo

    def start(self) -> None:
        """Start (from the checkout when given) and wait for /health."""
        if self.repo is None:
            super().start()
            return
        saved = os.environ.get("PYTHONPATH")
        os.environ["PYTHONPATH"] = str(self.repo)
        try:
            super().start()
        finally:
            if saved is None:
                os.environ.pop("PYTHONPATH", None)
            else:
                os.environ["PYTHONPATH"] = saved


def login(url: str) -> str:
    """The operator's session cookie."""
    request = urllib.request.Request(
        f"{url}/api/operator/login",
        data=json.dumps({"password": PASSWORD}).encode(),
        headers={"Content-Type": "application/json"},
    )
    with urllib.request.urlopen(request, timeout=30) as response:
        return response.headers["Set-Cookie"].split(";", 1)[0]


def upload(url: str, cookie: str, name: str, data: bytes) -> tuple[int, str]:
    """POST the file; its status and error (or "")."""
    request = urllib.request.Request(
        f"{url}/api/missions?name={name}",
        data=data,
        headers={"Cookie": cookie, "Content-Type": "application/octet-stream"},
    )
    try:
        with urllib.request.urlopen(request, timeout=UPLOAD_TIMEOUT_S) as response:
            return response.status, ""
    except urllib.error.HTTPError as err:
        body = err.read().decode(errors="replace")
        with contextlib.suppress(ValueError, KeyError):
            body = json.loads(body)["error"]
        return err.code, body[:200]


def probe_while(url: str, busy: threading.Event) -> list[float]:
    """/health latencies (s) while `busy` is set, one request every PROBE_EVERY_S."""
    latencies: list[float] = []
    while busy.is_set():
        started = time.perf_counter()
        try:
            with urllib.request.urlopen(f"{url}/health", timeout=UPLOAD_TIMEOUT_S) as response:
                response.read()
        except OSError:
            pass
        latencies.append(time.perf_counter() - started)
        time.sleep(max(0.0, PROBE_EVERY_S - (time.perf_counter() - started)))
    return latencies


def measured(url: str, cookie: str, name: str, data: bytes) -> dict:
    """One upload with the prober alongside."""
    busy = threading.Event()
    busy.set()
    found: list[list[float]] = []
    prober = threading.Thread(target=lambda: found.append(probe_while(url, busy)), daemon=True)
    prober.start()
    time.sleep(0.2)  # the prober is under way
    started = time.monotonic()
    status, error = upload(url, cookie, name, data)
    took = time.monotonic() - started
    busy.clear()
    prober.join(timeout=UPLOAD_TIMEOUT_S)
    latencies = sorted(found[0]) if found else []
    return {
        "bytes": len(data),
        "status": status,
        "error": error,
        "upload_s": round(took, 3),
        "longest_stall_ms": round(latencies[-1] * 1000, 1) if latencies else None,
        "health_p50_ms": round(latencies[len(latencies) // 2] * 1000, 1) if latencies else None,
        "probes": len(latencies),
    }


def make_folder() -> Path:
    """A fresh folder the embedded PostgreSQL's account (maybe another user) can traverse."""
    folder = Path(tempfile.mkdtemp(prefix="arena-uploads-"))
    folder.chmod(0o711)
    return folder


async def bench(repo: Path | None) -> dict:
    """Start the arena, upload the two files, stop it."""
    spec = benchmark_spec(robots=2, standing=2, width=960, height=540, focal_px=700.0)
    renderer = SceneRenderer(spec)
    camera = IpWebcamSim([renderer.encode(renderer.render(0.0))], fps=10)
    await camera.start()
    folder = make_folder()
    server = CheckoutServer(folder, repo)
    try:
        server.write_config(f"{camera.url}/video", renderer, spec)
        await asyncio.to_thread(server.start)
        cookie = await asyncio.to_thread(login, server.url)
        normal = long_csv(512 * 1024, agents=("r1", "r2"))
        results = {}
        for name, file, data in (
            ("normal", "normal.csv", normal),
            ("hostile", "bomb.xlsx", declaring("A1:XFD100000")),
        ):
            results[name] = await asyncio.to_thread(measured, server.url, cookie, file, data)
        return results
    finally:
        if server.process is not None:
            server.stop()
        await camera.stop()


def main() -> None:
    """Run once and print one JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repo", type=Path, help="run the server from this checkout")
    args = parser.parse_args()
    results = asyncio.run(bench(args.repo))
    results["server"] = str(args.repo) if args.repo else "this checkout"
    results["load_average"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(results))


if __name__ == "__main__":
    main()
