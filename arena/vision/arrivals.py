"""When a frame's bytes reached this machine: the kernel's receive time of a TCP socket's data.

A frame stamped when the event loop gets round to reading it is late by whatever else the loop
was doing at that moment (another camera's frame, a page's request, a game tick): a few
milliseconds at p95 on a busy server, which is a turning robot's overlay off by a pixel or two.
Linux stamps each packet it receives; with SO_TIMESTAMPNS set, a read through `recvmsg` hands
over the stamp of the last packet it read. `ArrivalSocket` reads so, and asyncio's transports
(aiohttp's, through its `socket_factory`) read through the socket's own `recv` and `recv_into`,
so that the source of a frame can ask the socket when the data it just parsed arrived. Elsewhere,
or where the option is refused, the socket reads as usual and has no stamp: the source stamps the
frame when it parses it, as before. So do the first reads after the first socket of the machine
asked for stamps: Linux turns stamping on a moment later (deferred work).
"""

from __future__ import annotations

import platform
import socket
import struct
import sys
import time
from typing import TYPE_CHECKING, Any

import aiohttp

if TYPE_CHECKING:
    from _typeshed import WriteableBuffer

# Python 3.11's socket module does not name it: Linux's generic value, which these machines use
# (alpha, mips, parisc and sparc number their socket options apart: no stamps there).
_SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
_GENERIC_MACHINES = {"x86_64", "amd64", "i386", "i686", "aarch64", "arm64", "armv7l", "armv6l",
                     "riscv64", "ppc64le", "s390x"}  # fmt: skip
_STAMPS = sys.platform == "linux" and (
    hasattr(socket, "SO_TIMESTAMPNS") or platform.machine() in _GENERIC_MACHINES
)
_TIMESPEC = struct.Struct("@ll")  # the kernel's struct timespec: seconds, nanoseconds
_ANCILLARY_BYTES = socket.CMSG_SPACE(_TIMESPEC.size)
# A stamp older than this (or in the future) is not believed: the wall clock was set meanwhile.
MAX_ARRIVAL_AGE_S = 1.0


class ArrivalSocket(socket.socket):
    """A TCP socket that tells `stamps` the kernel's receive time of the data it reads."""

    def __init__(self, stamps: ArrivalSockets, family: int, kind: int, proto: int = 0) -> None:
        super().__init__(family, kind, proto)
        self._stamps = stamps
        self.stamping = False
        if _STAMPS:
            try:
                self.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
            except OSError:
                pass  # refused: an ordinary socket
            else:
                self.stamping = True

    def recv(self, bufsize: int, flags: int = 0) -> bytes:
        if not self.stamping:
            return super().recv(bufsize, flags)
        data, ancillary, _, _ = self.recvmsg(bufsize, _ANCILLARY_BYTES, flags)
        self._note(ancillary)
        return data

    def recv_into(self, buffer: WriteableBuffer, nbytes: int = 0, flags: int = 0) -> int:
        if not self.stamping:
            return super().recv_into(buffer, nbytes, flags)
        view = memoryview(buffer).cast("B")
        count, ancillary, _, _ = self.recvmsg_into(
            [view[:nbytes] if nbytes else view], _ANCILLARY_BYTES, flags
        )
        self._note(ancillary)
        return count

    def _note(self, ancillary: list[tuple[int, int, bytes]]) -> None:
        stamp = None  # a read without one leaves no older read's stamp behind
        for level, kind, data in ancillary:
            if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS:
                seconds, nanoseconds = _TIMESPEC.unpack_from(data)
                stamp = seconds + nanoseconds * 1e-9
        self._stamps.arrival_rt = stamp


class ArrivalSockets:
    """The `socket_factory` of one source's connections (one at a time: a stream, or one shot
    after another), which knows when the data they last read arrived."""

    def __init__(self) -> None:
        self.arrival_rt: float | None = None  # CLOCK_REALTIME, as the kernel stamps

    def __call__(self, addr_info: tuple[Any, ...]) -> ArrivalSocket:
        family, kind, proto = addr_info[:3]
        return ArrivalSocket(self, family, kind, proto)

    def connector(self) -> aiohttp.TCPConnector:
        return aiohttp.TCPConnector(socket_factory=self)

    def arrival(self) -> float | None:
        """When the data last read arrived, on time.monotonic's clock (None: not known)."""
        stamp = self.arrival_rt
        if stamp is None:
            return None
        now = time.monotonic()
        arrival = stamp - (time.time() - now)
        return arrival if 0.0 <= now - arrival <= MAX_ARRIVAL_AGE_S else None
