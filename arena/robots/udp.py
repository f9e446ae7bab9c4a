"""UDP pose stream: one datagram per new pose to each robot's configured destination.

Two formats: `json` (`{"robot", "t", "x", "y", "yaw", "seq"}`, SI units) and `seed002`, the text
`str([cx, cy, x1, y1, x0, y0, W, H])` that seed 002's camera sent and its robot parses with
`data[1:-1].split(',')`: the marker's centre, its corner 1 (front right) and corner 0 (front left)
and the arena's width and height, in millimetres in the world frame.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import socket
from collections.abc import Mapping
from dataclasses import dataclass

from arena.model.seed_steering import marker_corners
from arena.model.types import RobotPose

_LOGGER = logging.getLogger(__name__)


@dataclass(frozen=True)
class UdpTarget:
    """Where and how one robot's poses are streamed."""

    host: str
    port: int
    format: str = "json"
    marker_size_m: float = 0.0  # seed002: the corners are the marker's, from the pose
    arena_size_m: tuple[float, float] = (0.0, 0.0)  # seed002: W and H


def pose_datagram(pose: RobotPose, seq: int) -> bytes:
    """The JSON datagram for one pose: `{"robot", "t", "x", "y", "yaw", "seq"}`."""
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


def seed002_values(
    pose: RobotPose, marker_size_m: float, arena_size_m: tuple[float, float]
) -> list[float]:
    """`[cx, cy, x1, y1, x0, y0, W, H]` in millimetres: the marker's +y is the robot's forward,
    so its corner 0 (printed top left) is front left and corner 1 (top right) front right."""
    front_left, front_right, _, _ = marker_corners(pose.pose, marker_size_m / 2.0)
    metres = (pose.pose.x, pose.pose.y, *front_right, *front_left, *arena_size_m)
    return [round(float(v) * 1000.0, 2) for v in metres]  # numpy floats print as np.float64(…)


def seed002_datagram(
    pose: RobotPose, marker_size_m: float, arena_size_m: tuple[float, float]
) -> bytes:
    """The text of the Python list `seed002_values(...)`, as seed 002's camera sent it."""
    return str(seed002_values(pose, marker_size_m, arena_size_m)).encode()


def datagram(target: UdpTarget, pose: RobotPose, seq: int) -> bytes:
    """The datagram for `pose` in `target`'s format."""
    if target.format == "seed002":
        return seed002_datagram(pose, target.marker_size_m, target.arena_size_m)
    return pose_datagram(pose, seq)


class _Sink(asyncio.DatagramProtocol):
    """Counts send errors (e.g. ICMP port unreachable); loss is expected and tolerated."""

    def __init__(self) -> None:
        self.errors = 0

    def error_received(self, exc: Exception) -> None:
        """A previous datagram bounced; the receiver may just not be up yet."""
        self.errors += 1


class UdpPoseStream:
    """Sends each new pose of a robot with a UDP destination; fire and forget, never blocks."""

    def __init__(self, targets: Mapping[str, UdpTarget]) -> None:
        """Stream to `targets` (robot name -> target) once started."""
        self._wanted = dict(targets)
        self._targets: dict[str, tuple[UdpTarget, tuple[str, int]]] = {}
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
        for robot, target in self._wanted.items():
            try:
                infos = await loop.getaddrinfo(
                    target.host, target.port, family=socket.AF_INET, type=socket.SOCK_DGRAM
                )
            except OSError as err:
                _LOGGER.warning("udp_pose of %s: cannot resolve %s: %s", robot, target.host, err)
                continue
            address = infos[0][4]  # AF_INET: (host, port)
            self._targets[robot] = (target, (str(address[0]), int(address[1])))
        self._transport, _ = await loop.create_datagram_endpoint(
            lambda: self._sink, family=socket.AF_INET
        )

    def send(self, pose: RobotPose) -> bool:
        """Send `pose` if its robot streams and it is newer than the last one sent."""
        found = self._targets.get(pose.robot)
        if found is None or self._transport is None:
            return False
        if pose.t <= self._last_t.get(pose.robot, float("-inf")):
            return False
        if not all(map(math.isfinite, (pose.pose.x, pose.pose.y, pose.pose.yaw))):
            return False  # a receiver parsing floats would take "nan" for a position
        target, address = found
        self._last_t[pose.robot] = pose.t
        seq = self._seq.get(pose.robot, 0) + 1
        self._seq[pose.robot] = seq
        try:
            self._transport.sendto(datagram(target, pose, seq), address)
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
