"""One server per data directory: an OS file lock (flock) held for the life of the process."""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

LOCK_FILE = "arena.lock"


class DataDirLocked(RuntimeError):
    """Another process holds the data directory; the message names its PID."""

    def __init__(self, data_dir: Path, pid: int | None) -> None:
        """Say which directory is taken and, when the lock file tells, by which process."""
        who = f"process {pid}" if pid is not None else "another process"
        super().__init__(
            f"the data directory {data_dir} is in use by {who} (another arena serve?); "
            "stop it or choose another --data-dir"
        )
        self.pid = pid


class DataDirLock:
    """An exclusive, non-blocking flock on `<data_dir>/arena.lock`, released when closed.

    The kernel drops the lock when the process dies, however it dies, so a crash never leaves
    a directory locked. The lock file holds the owner's PID for the message of a second server.
    """

    def __init__(self, data_dir: Path, fd: int) -> None:
        """Wrap an already locked file descriptor; use `DataDirLock.acquire`."""
        self.data_dir = data_dir
        self._fd: int | None = fd

    @classmethod
    def acquire(cls, data_dir: Path) -> DataDirLock:
        """Lock `data_dir` (created if missing) or raise DataDirLocked, changing nothing in it."""
        data_dir = Path(data_dir)
        data_dir.mkdir(parents=True, exist_ok=True)
        path = data_dir / LOCK_FILE
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = _read_pid(fd)
            os.close(fd)
            raise DataDirLocked(data_dir.resolve(), pid) from None
        except BaseException:
            os.close(fd)
            raise
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        return cls(data_dir, fd)

    @property
    def held(self) -> bool:
        """Whether this object still holds the lock."""
        return self._fd is not None

    def release(self) -> None:
        """Unlock (closing the descriptor drops the flock); the file stays, emptied."""
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        try:
            os.ftruncate(fd, 0)
        finally:
            os.close(fd)

    def __enter__(self) -> DataDirLock:
        """Use as a context manager: the lock is released on exit."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Release the lock."""
        self.release()


def _read_pid(fd: int) -> int | None:
    """The PID the current owner wrote into the lock file, if it reads as one."""
    try:
        text = os.pread(fd, 32, 0).decode("ascii").strip()
    except (OSError, UnicodeDecodeError):
        return None
    return int(text) if text.isdigit() else None
