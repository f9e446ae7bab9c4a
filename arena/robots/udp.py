"""UDP pose stream: one JSON datagram per new pose to each robot's configured destination."""

from __future__ import annotations

import asyncio
import json
import logging
import socket
from collections.abc import Mapping

from arena.model.types import RobotPose

_LOGGER = logging.getLogger(__name__)


def pose_datagram(pose: RobotPose, seq: int) -> bytes:
    """The datagram for one pose: `{"robot", "t", "x", "y", "yaw", "seq"}`."""
    return json.dumps(
        {
            "robot": pose.robot,
            "t": round(pose.t, 6),
            "x": round(pose.pose.x, 6),
            "y": round(pose.pose.y, 6),
            "yaw": round(pose.pose.yaw, 6),
            "seq": seq,
        },
        separators=(",", ":"),
    ).encode()


class _Sink(asyncio.DatagramProtocol):
    """Counts send errors (e.g. ICMP port unreachable); loss is expected and tolerated."""

    def __init__(self) -> None:
        """Start with no send errors counted."""
        self.errors = 0

    def error_received(self, exc: Exception) -> None:
        """A previous datagram bounced; the receiver may just not be up yet."""
        self.errors += 1


class UdpPoseStream:
    """Sends each new pose of a robot with a UDP destination; fire and forget, never blocks."""

    def __init__(self, destinations: Mapping[str, tuple[str, int]]) -> None:
        """Stream to `destinations` (robot name -> (host, port)) once started."""
        self._wanted = dict(destinations)
        self._addresses: dict[str, tuple[str, int]] = {}
        self._seq: dict[str, int] = {}
        self._last_t: dict[str, float] = {}
        self._transport: asyncio.DatagramTransport | None = None
        self._sink = _Sink()
        self.sent = 0

    @property
    def errors(self) -> int:
        """Datagrams that could not be delivered (as far as the kernel told us)."""
        return self._sink.errors

    async def start(self) -> None:
        """Resolve the destinations once and open one unconnected IPv4 socket."""
        if not self._wanted:
            return
        loop = asyncio.get_running_loop()
        for robot, (host, port) in self._wanted.items():
            try:
                infos = await loop.getaddrinfo(
                    host, port, family=socket.AF_INET, type=socket.SOCK_DGRAM
                )
            except OSError as err:
                _LOGGER.warning("udp_pose of %s: cannot resolve %s: %s", robot, host, err)
                continue
            address = infos[0][4]  # AF_INET: (host, port)
            self._addresses[robot] = (str(address[0]), int(address[1]))
        self._transport, _ = await loop.create_datagram_endpoint(
            lambda: self._sink, family=socket.AF_INET
        )

    def send(self, pose: RobotPose) -> bool:
        """Send `pose` if its robot streams and it is newer than the last one sent."""
        address = self._addresses.get(pose.robot)
        if address is None or self._transport is None:
            return False
        if pose.t <= self._last_t.get(pose.robot, float("-inf")):
            return False
        self._last_t[pose.robot] = pose.t
        seq = self._seq.get(pose.robot, 0) + 1
        self._seq[pose.robot] = seq
        try:
            self._transport.sendto(pose_datagram(pose, seq), address)
        except OSError:
            self._sink.errors += 1
            return False
        self.sent += 1
        return True

    def close(self) -> None:
        """Close the socket."""
        if self._transport is not None:
            self._transport.close()
            self._transport = None
