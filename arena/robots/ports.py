"""The pool of per-robot TCP ports handed out by the main-port handshake."""

from __future__ import annotations


class PortPool:
    """Free/used bookkeeping for a fixed set of ports; lowest free port first."""

    def __init__(self, ports: range | list[int]) -> None:
        """Create a pool where every port of `ports` is free."""
        self._all = tuple(sorted(set(ports)))
        self._free = set(self._all)

    @property
    def ports(self) -> tuple[int, ...]:
        """Every port of the pool, free or not."""
        return self._all

    @property
    def free(self) -> int:
        """How many ports are free."""
        return len(self._free)

    @property
    def size(self) -> int:
        """How many ports the pool has."""
        return len(self._all)

    def is_free(self, port: int) -> bool:
        """Whether `port` is currently free."""
        return port in self._free

    def acquire(self) -> int | None:
        """Take the lowest free port, or None when the pool is exhausted."""
        if not self._free:
            return None
        port = min(self._free)
        self._free.remove(port)
        return port

    def release(self, port: int) -> None:
        """Give `port` back; releasing a free or foreign port is a bug."""
        if port not in self._all:
            raise ValueError(f"port {port} is not in the pool")
        if port in self._free:
            raise ValueError(f"port {port} is already free")
        self._free.add(port)

    def remove(self, port: int) -> None:
        """Take `port` out of the pool for good (it could not be bound)."""
        self._free.discard(port)
        self._all = tuple(p for p in self._all if p != port)
