"""Free loopback ports for simulated arenas: tests, benchmarks and demos pick them at run time."""

from __future__ import annotations

import random
import socket


def free_port_block(count: int) -> int:
    """The first of `count` consecutive loopback TCP ports that are free right now."""
    rng = random.Random()
    for _ in range(200):
        base = rng.randrange(20000, 60000 - count)
        sockets = []
        try:
            for port in range(base, base + count):
                sock = socket.socket()
                sockets.append(sock)
                sock.bind(("127.0.0.1", port))
            return base
        except OSError:
            continue
        finally:
            for sock in sockets:
                sock.close()
    raise RuntimeError("no free block of ports")
