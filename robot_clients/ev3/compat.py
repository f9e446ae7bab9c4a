"""Standard library imports that also resolve on Pybricks MicroPython (u-prefixed modules)."""

try:
    import socket
except ImportError:  # MicroPython
    import usocket as socket

try:
    import select
except ImportError:  # MicroPython
    import uselect as select

try:
    import json
except ImportError:  # MicroPython
    import ujson as json

import time


def monotonic():
    """Seconds on a clock that never goes back."""
    if hasattr(time, "monotonic"):
        return time.monotonic()
    return time.ticks_ms() / 1000.0  # MicroPython


__all__ = ["json", "monotonic", "select", "socket", "time"]
