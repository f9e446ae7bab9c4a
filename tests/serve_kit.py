"""`arena serve` as a subprocess: started, waited for over HTTP, stopped with SIGTERM."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
ARENA = [sys.executable, "-m", "arena"]


def free_port() -> int:
    """A TCP port that is free on 127.0.0.1 right now."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def get_json(url: str) -> dict:
    """GET `url` and decode its JSON body."""
    with urllib.request.urlopen(url, timeout=5) as response:
        return json.loads(response.read())


class Server:
    """`arena serve` in a subprocess, stopped with SIGTERM."""

    def __init__(
        self, config: Path, data_dir: Path, command: list[str] = ARENA, cwd: Path = REPO
    ) -> None:
        """Remember how to start it: `command serve ...` run in `cwd`."""
        self.command, self.cwd = command, cwd
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.args = ["serve", "--config", str(config), "--port", str(self.port),
                     "--data-dir", str(data_dir)]  # fmt: skip
        self.process: subprocess.Popen[str] | None = None
        self._lines: list[str] = []
        self._reader: threading.Thread | None = None

    @property
    def log(self) -> str:
        """What the server has written so far (stdout and stderr)."""
        return "".join(self._lines)

    def wait_for_log(self, text: str, timeout: float = 15) -> None:
        """Wait until the server's log contains `text` (fails with the log when it does not)."""
        deadline = time.monotonic() + timeout
        while text not in self.log:
            assert time.monotonic() < deadline, (
                f"{text!r} not logged within {timeout} s:\n{self.log}"
            )
            time.sleep(0.1)

    def _read(self) -> None:
        """Collect the server's output line by line (a thread: the pipe must not fill up)."""
        assert self.process is not None and self.process.stdout is not None
        for line in self.process.stdout:
            self._lines.append(line)

    def start(self, timeout: float = 60) -> dict:
        """Start and wait until /health answers; return the health document."""
        env = {k: v for k, v in os.environ.items() if k != "ARENA_DATABASE_URL"}
        self.process = subprocess.Popen(
            [*self.command, *self.args], cwd=self.cwd, env=env, text=True,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        )  # fmt: skip
        self._lines = []
        self._reader = threading.Thread(target=self._read, name="serve-log", daemon=True)
        self._reader.start()
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                self._reader.join(timeout=5)
                raise AssertionError(f"arena serve exited early:\n{self.log}")
            try:
                return get_json(f"{self.url}/health")
            except OSError:
                time.sleep(0.2)
        raise AssertionError("arena serve did not answer /health in time")

    def stop(self) -> tuple[int, str]:
        """SIGTERM, wait, and return the exit code and the log."""
        assert self.process is not None
        assert self._reader is not None
        self.process.send_signal(signal.SIGTERM)
        code = self.process.wait(timeout=30)
        self._reader.join(timeout=10)
        return code, self.log
