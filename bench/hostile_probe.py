"""The /health prober of bench/hostile.py, a process of its own (standard library only, so it
starts fast): prints `ready`, asks `/health` every 50 ms until stdin closes, then prints the
latencies in seconds (null for a failed probe) as one JSON line.

    python -m bench.hostile_probe http://127.0.0.1:8080
"""

from __future__ import annotations

import contextlib
import http.client
import json
import sys
import threading
import time


def probe(host: str, port: int) -> float | None:
    """One GET /health on a fresh connection: seconds, or None when it failed."""
    started = time.perf_counter()
    try:
        conn = http.client.HTTPConnection(host, port, timeout=2)
        conn.request("GET", "/health")
        ok = conn.getresponse().status == 200
        conn.close()
    except OSError:
        return None
    return time.perf_counter() - started if ok else None


def main() -> None:
    """Probe until stdin is closed."""
    host, port = sys.argv[1].removeprefix("http://").split(":")
    done = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.read(), done.set()), daemon=True).start()
    latencies = []
    print("ready", flush=True)
    while not done.is_set():
        started = time.perf_counter()
        latencies.append(probe(host, int(port)))
        done.wait(max(0.0, 0.05 - (time.perf_counter() - started)))
    with contextlib.suppress(BrokenPipeError):  # the benchmark went away without reading
        print(json.dumps(latencies), flush=True)


if __name__ == "__main__":
    main()
