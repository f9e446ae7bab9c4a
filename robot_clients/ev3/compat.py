"""What differs between CPython 3.5+ and (Pybricks) MicroPython, in one place.

Everything here works on both: modules under their MicroPython names when the CPython ones are
missing, a monotonic clock, jitter without `random`, waiting for a socket without `select.select`
(MicroPython's unix port, which Pybricks on the EV3 is built on, only has `poll`), and a send that
does not need `sendall`.
"""

import sys

try:
    import socket
except ImportError:  # MicroPython without weak links
    import usocket as socket

try:
    import select
except ImportError:  # MicroPython without weak links
    import uselect as select

try:
    import json
except ImportError:  # MicroPython without weak links
    import ujson as json

try:
    import os
except ImportError:  # MicroPython without weak links
    try:
        import uos as os
    except ImportError:
        os = None

import time

IMPLEMENTATION = getattr(getattr(sys, "implementation", None), "name", "cpython")
IS_MICROPYTHON = IMPLEMENTATION == "micropython"


class _TicksClock(object):
    """Seconds from MicroPython's wrapping millisecond ticks, added up so they never wrap."""

    def __init__(self):
        """Start at zero now."""
        self._last = time.ticks_ms()
        self._total_ms = 0

    def __call__(self):
        """Seconds since the clock was made (call it at least every few days)."""
        now = time.ticks_ms()
        step = time.ticks_diff(now, self._last)
        if step > 0:
            self._total_ms += step
        self._last = now
        return self._total_ms / 1000.0


class _WallClock(object):
    """Last resort: time.time(), held so that it never goes back."""

    def __init__(self):
        """Start from the current wall time."""
        self._last = float(time.time())

    def __call__(self):
        """Seconds that never decrease (a wall clock step back is absorbed)."""
        now = float(time.time())
        if now > self._last:
            self._last = now
        return self._last


def make_monotonic():
    """The best monotonic clock here: time.monotonic, else ticks_ms/ticks_diff, else time.time."""
    if hasattr(time, "monotonic"):
        return time.monotonic
    if hasattr(time, "ticks_ms") and hasattr(time, "ticks_diff"):
        return _TicksClock()
    return _WallClock()


monotonic = make_monotonic()
if hasattr(time, "monotonic"):
    CLOCK_NAME = "time.monotonic"
elif hasattr(time, "ticks_ms"):
    CLOCK_NAME = "time.ticks_ms"
else:
    CLOCK_NAME = "time.time"


def _seed():
    """A seed from os.urandom when there is one, else from the clocks."""
    seed = 0
    if os is not None and hasattr(os, "urandom"):
        try:
            for byte in bytearray(os.urandom(4)):
                seed = (seed * 256 + byte) % 65521
        except (OSError, NotImplementedError):
            seed = 0
    if not seed:
        seed = int(time.time() * 1000) % 65521
        if hasattr(time, "ticks_us"):
            seed = (seed + time.ticks_us()) % 65521
    return seed or 1


class Jitter(object):
    """Uniform numbers in [0, 1) for backoff jitter, without the `random` module.

    A small multiplicative congruential generator (x = 75 x mod 65537) whose products stay
    far below MicroPython's small-int limit; plenty for spreading reconnect attempts.
    """

    def __init__(self, seed=None):
        """Seed from `seed`, else from os.urandom or the clock."""
        self._x = (seed if seed is not None else _seed()) % 65537 or 1

    def random(self):
        """The next number in [0, 1)."""
        self._x = (self._x * 75) % 65537
        return (self._x - 1) / 65536.0


class Waiter(object):
    """Wait until one socket is readable: select.poll where there is one, else select.select."""

    def __init__(self, sock):
        """Watch `sock` for input."""
        self.sock = sock
        self._poll = None
        if hasattr(select, "poll"):
            self._poll = select.poll()
            self._poll.register(sock, select.POLLIN)

    def readable(self, timeout_s):
        """True when the socket has data (or was closed or failed) within timeout_s seconds."""
        timeout_s = max(0.0, timeout_s)
        if self._poll is not None:
            return bool(self._poll.poll(int(timeout_s * 1000.0 + 0.999)))
        ready, _, _ = select.select([self.sock], [], [], timeout_s)
        return bool(ready)

    def close(self):
        """Stop watching the socket."""
        if self._poll is not None:
            try:
                self._poll.unregister(self.sock)
            except (OSError, KeyError, ValueError):
                pass
            self._poll = None


def send_all(sock, data):
    """Write all of `data` (bytes) to a blocking socket."""
    if hasattr(sock, "sendall"):
        sock.sendall(data)
        return
    view = memoryview(data)
    while len(view):
        sent = sock.send(view)
        if sent is None:
            sent = 0
        view = view[sent:]


def to_text(data):
    """bytes -> str (UTF-8); raises ValueError (UnicodeError is one) on bad bytes."""
    if isinstance(data, str):
        return data
    return bytes(data).decode("utf-8")


def write_err(text):
    """Write text to stderr (sys.stderr, else print)."""
    stream = getattr(sys, "stderr", None)
    if stream is not None:
        stream.write(text)
    else:  # pragma: no cover - every known port has sys.stderr
        print(text, end="")


__all__ = [
    "CLOCK_NAME",
    "IMPLEMENTATION",
    "IS_MICROPYTHON",
    "Jitter",
    "Waiter",
    "json",
    "make_monotonic",
    "monotonic",
    "select",
    "send_all",
    "socket",
    "time",
    "to_text",
    "write_err",
]
