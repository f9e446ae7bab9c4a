"""Worker threads that give way: work that may wait runs below the threads that must not."""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from concurrent.futures import ThreadPoolExecutor

NICENESS = 10  # CFS gives a nice-0 thread ~9x the CPU of a nice-10 one


def lower_priority() -> None:
    """Lower the calling thread's scheduling priority (Linux, where a thread has its own nice
    value; elsewhere setpriority's "process" would be the whole process or another one)."""
    if sys.platform != "linux":
        return
    tid = threading.get_native_id()
    with contextlib.suppress(OSError):  # not allowed here: run at the same priority
        os.setpriority(os.PRIO_PROCESS, tid, os.getpriority(os.PRIO_PROCESS, tid) + NICENESS)


def background_executor(workers: int, name: str) -> ThreadPoolExecutor:
    """A pool whose threads run below the priority of the thread that made it."""
    return ThreadPoolExecutor(workers, thread_name_prefix=name, initializer=lower_priority)
