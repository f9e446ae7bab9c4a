"""Process and port helpers for the embedded cluster: pid files, /proc, loopback ports."""

from __future__ import annotations

import asyncio
import contextlib
import os
import socket
import time
from pathlib import Path


def read_pidfile_at(path: Path) -> int | None:
    """The PID on the first line of a lock file, or None."""
    try:
        return int(path.read_text(encoding="utf-8").split("\n", 1)[0])
    except (OSError, ValueError):
        return None


def read_pidfile(data_dir: Path) -> tuple[int, int | None] | None:
    """(pid, port) from `data_dir/postmaster.pid`, or None when absent or unreadable."""
    try:
        lines = (data_dir / "postmaster.pid").read_text(encoding="utf-8").splitlines()
        pid = int(lines[0])
    except (OSError, ValueError, IndexError):
        return None
    port = int(lines[3]) if len(lines) > 3 and lines[3].strip().isdigit() else None
    return pid, port


def pidfile_status(data_dir: Path) -> str | None:
    """The postmaster's state from line 8 of `data_dir/postmaster.pid` (`ready`, `stopping`, ...)."""
    try:
        lines = (data_dir / "postmaster.pid").read_text(encoding="utf-8").splitlines()
    except OSError:
        return None
    status = lines[7].strip() if len(lines) > 7 else ""
    return status or None


def is_alive(pid: int) -> bool:
    """True when a process with this PID exists and runs (exited but unreaped zombies do not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    try:
        state = Path(f"/proc/{pid}/stat").read_text(encoding="utf-8").rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True  # no /proc: the signal check is all we have
    # The postmaster is a daemon whose parent (often PID 1) reaps it whenever it gets round to it.
    return state not in ("Z", "X")


def serves(pid: int, data_dir: Path) -> bool:
    """True when `pid` is a running postgres process of `data_dir`, not a recycled PID."""
    if not is_alive(pid):
        return False
    try:
        comm = Path(f"/proc/{pid}/comm").read_text(encoding="utf-8").strip()
    except OSError:
        return True  # no /proc: trust the liveness check like pg_ctl does
    if comm not in ("postgres", "postmaster"):
        return False
    try:
        # Every server process runs with the data directory as its working directory.
        return Path(os.readlink(f"/proc/{pid}/cwd")) == data_dir
    except OSError:
        return True


def servers_in(data_dir: Path) -> set[int]:
    """Running postgres processes whose working directory is `data_dir` (orphans included)."""
    found: set[int] = set()
    for entry in Path("/proc").glob("[0-9]*"):
        with contextlib.suppress(OSError, ValueError):
            if (entry / "comm").read_text(encoding="utf-8").strip() != "postgres":
                continue
            if Path(os.readlink(entry / "cwd")) == data_dir and is_alive(int(entry.name)):
                found.add(int(entry.name))
    return found


def descendants(pid: int) -> set[int]:
    """PIDs of every process below `pid` (its backends and helpers), from /proc."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").glob("[0-9]*"):
        try:
            fields = (entry / "stat").read_text(encoding="utf-8").rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        parents[int(entry.name)] = int(fields[1])
    found: set[int] = set()
    frontier = {pid}
    while frontier:
        children = {child for child, parent in parents.items() if parent in frontier}
        frontier = children - found
        found |= children
    return found


async def wait_gone(pids: set[int], within: float) -> bool:
    """Wait until none of `pids` is alive; False when some still are after `within` seconds."""
    deadline = time.monotonic() + within
    while any(is_alive(pid) for pid in pids):
        if time.monotonic() > deadline:
            return False
        await asyncio.sleep(0.05)
    return True


def port_is_free(port: int) -> bool:
    """True when 127.0.0.1:`port` can be bound (as PostgreSQL would, with SO_REUSEADDR)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def log_tail(path: Path, lines: int = 15) -> str:
    """The last lines of a log file ("" when it cannot be read)."""
    with contextlib.suppress(OSError):
        return "\n".join(path.read_text(encoding="utf-8", errors="replace").splitlines()[-lines:])
    return ""
