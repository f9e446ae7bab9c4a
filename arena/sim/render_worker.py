"""A renderer in a process of its own: a simulated camera is a phone, not a thread of the server.

`RenderWorker(setup, *args)` starts a child Python that builds `render = setup(*args)` once and then
answers every `worker(*request)` with `render(*request)`. A render makes a hundred OpenCV calls, and
in a thread each of them gives the interpreter lock away and waits to get it back from the server's
busy event loop (up to the 5 ms switch interval each time): 10 ms of work took 35 ms and more.
In a child only the call itself crosses: the caller's thread blocks on the pipe without the lock.

Requests and results are pickled (both ends are this program) with a length prefix over the
child's stdin and stdout; `setup` must be importable by name (a module-level function). Calls may
come from several threads: one runs at a time. The child renders with one OpenCV thread (the
process is the unit of parallelism), at the `nice` it was given (a camera that matters less yields
the CPU when it is short), ignores Ctrl+C (the parent stops it), and exits when its stdin closes:
on `close()`, or when the parent dies.
"""

from __future__ import annotations

import os
import pickle
import signal
import struct
import subprocess
import sys
import threading
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

_HEADER = struct.Struct("<Q")
_ROOT = Path(__file__).resolve().parents[2]  # where the child imports `arena` from
_CHILD = f"import sys; sys.path.insert(0, {str(_ROOT)!r}); import {__name__} as w; w.serve()"
CLOSE_TIMEOUT_S = 5.0


class RenderError(RuntimeError):
    """The render raised in the child, or the child is gone."""


def _write(stream: IO[bytes], message: object) -> None:
    """One length-prefixed pickled message."""
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def _read(stream: IO[bytes]) -> Any:
    """One message, or raises EOFError when the other end closed."""
    head = stream.read(_HEADER.size)
    if len(head) < _HEADER.size:
        raise EOFError
    size = _HEADER.unpack(head)[0]
    data = stream.read(size)
    if len(data) < size:
        raise EOFError
    return pickle.loads(data)  # our own child's pipe, never the network's


class RenderWorker:
    """A child process that renders; call it (blocking: from a worker thread) after `start()`."""

    def __init__(self, setup: Callable[..., Callable[..., Any]], *args: Any, nice: int = 0) -> None:
        """Nothing runs until `start`; `nice` is added to the child's niceness (0..19)."""
        if not 0 <= nice <= 19:
            raise ValueError(f"nice must be 0..19, not {nice}")
        self._setup = (setup, args, nice)
        self._process: subprocess.Popen[bytes] | None = None
        self._lock = threading.Lock()
        self.calls = 0

    @property
    def pid(self) -> int | None:
        """The child's process id while it runs."""
        return None if self._process is None else self._process.pid

    def start(self) -> None:
        """Start the child and wait until it has built its renderer (blocking: seconds).

        Raises RenderError with the child's traceback when `setup` failed."""
        process = subprocess.Popen(
            [sys.executable, "-c", _CHILD], stdin=subprocess.PIPE, stdout=subprocess.PIPE
        )
        self._process = process
        try:
            self._exchange(self._setup)
        except BaseException:
            self.close()
            raise

    def __call__(self, *request: Any) -> Any:
        """`render(*request)` in the child; RenderError if it raised there or the child is gone."""
        return self._exchange(request)

    def _exchange(self, message: object) -> Any:
        """Send one message, return the answer's result (one exchange at a time)."""
        with self._lock:
            process = self._process
            if process is None or process.stdin is None or process.stdout is None:
                raise RenderError("the render process is not running")
            try:
                _write(process.stdin, message)
                ok, result = _read(process.stdout)
            except (OSError, EOFError) as err:
                raise RenderError(f"the render process ended ({process.poll()})") from err
            self.calls += 1
        if not ok:
            raise RenderError(result)
        return result

    def close(self) -> None:
        """Stop the child (after the call in flight, if any) and wait for it to exit."""
        got = self._lock.acquire(timeout=CLOSE_TIMEOUT_S)
        try:
            process, self._process = self._process, None
        finally:
            if got:
                self._lock.release()
        if process is None:
            return
        if process.stdin is not None:
            process.stdin.close()  # the child's read ends: it exits
        try:
            process.wait(timeout=CLOSE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        if process.stdout is not None:
            process.stdout.close()


def serve() -> None:
    """The child's side: build the renderer from the first message, then answer until EOF."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    requests, answers = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # a print in a renderer must not break the pipe's messages
    import cv2

    cv2.setNumThreads(1)
    try:
        setup, args, nice = _read(requests)
        if nice:
            os.nice(nice)
        render = setup(*args)
    except EOFError:
        return
    except Exception:
        _write(answers, (False, traceback.format_exc()))
        return
    _write(answers, (True, None))
    while True:
        try:
            request = _read(requests)
        except EOFError:
            return
        try:
            answer = (True, render(*request))
        except Exception as err:
            answer = (False, f"{type(err).__name__}: {err}")
        try:
            _write(answers, answer)
        except BrokenPipeError:
            return
