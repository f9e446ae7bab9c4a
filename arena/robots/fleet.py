"""Every configured robot as one object: the TCP gateway plus the UDP pose stream."""

from __future__ import annotations

import logging
from collections.abc import Callable

from arena.config import ArenaConfig
from arena.model.types import DriveCommand, OdometrySample, RobotPose
from arena.robots.gateway import RobotGateway
from arena.robots.state import LinkState
from arena.robots.udp import UdpPoseStream, UdpTarget

_LOGGER = logging.getLogger(__name__)


class RobotFleet:
    """Starts and stops the gateway and the pose stream together; fed poses by `on_pose`."""

    def __init__(
        self,
        config: ArenaConfig,
        on_odometry: Callable[[OdometrySample], None],
        on_link_state: Callable[[LinkState], None],
        on_drive_sent: Callable[[DriveCommand], None] | None = None,
    ) -> None:
        """Prepare the gateway and pose stream for `config`; callbacks get odometry and link changes."""
        self.gateway = RobotGateway(config, on_odometry, on_link_state, on_drive_sent=on_drive_sent)
        self.has_robots = bool(config.robots)
        arena_size_m = config.arena_size_m()
        self.udp = UdpPoseStream(
            {
                r.name: UdpTarget(*r.udp_pose, r.udp_format, r.marker_size_m, arena_size_m)
                for r in config.robots
                if r.udp_pose
            }
        )

    async def start(self) -> None:
        """Open the gateway's ports and the UDP socket (no ports when no robot is configured)."""
        if not self.has_robots:
            _LOGGER.info("no [[robots]] configured: robot gateway not started")
            return
        try:
            await self.gateway.start()
        except OSError as err:
            port = self.gateway.main_port
            raise OSError(err.errno, f"robot gateway main port {port}: {err.strerror}") from err
        await self.udp.start()

    async def stop(self) -> None:
        """Stop every robot, close the gateway, then the UDP socket."""
        if self.gateway.running:
            await self.gateway.stop()
        self.udp.close()

    def on_pose(self, pose: RobotPose) -> None:
        """A new tracked pose: stream it to the robot's UDP destination, if it has one."""
        self.udp.send(pose)
