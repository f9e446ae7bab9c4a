"""Simulated robots' phone cameras as live frame producers for the IP Webcam simulator."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path

from arena.model.fpv import CameraMount, Intrinsics
from arena.model.types import Pose2D
from arena.sim.fpv.floor import FloorTexture
from arena.sim.fpv.renderer import FpvRenderer
from arena.sim.fpv.world import DEFAULT_INTRINSICS, DEFAULT_MOUNT, FpvWorld, RobotBox
from arena.vision.camera_model import CameraModel


class FpvCamera:
    """Calling it renders one JPEG of what the robot's camera sees now.

    `poses(t)` returns every robot's pose at time t by name (a robot without one yet is left out);
    the camera's own robot is `name`, the others are drawn as `box`-shaped robots. It is called
    from a worker thread, so it must only read (e.g. attributes that are replaced, not mutated).
    """

    def __init__(
        self,
        name: str,
        renderer: FpvRenderer,
        poses: Callable[[float], Mapping[str, Pose2D]],
        box: RobotBox | None = None,
    ) -> None:
        """A camera on robot `name`."""
        self.name = name
        self.renderer = renderer
        self._poses = poses
        self._box = box or RobotBox(Pose2D(0.0, 0.0, 0.0))
        self.last_pose: Pose2D | None = None  # the pose of the latest frame

    def __call__(self, t: float | None = None) -> bytes:
        """Render and encode the view at capture time t (default now; a blank floor view while
        the robot has no pose): the frame shows the robots where they are at t, so the pose the
        server stamps on it for t is the one it shows (not the last physics tick's)."""
        poses = dict(self._poses(time.monotonic() if t is None else t))
        own = poses.pop(self.name, None) or self.last_pose or Pose2D(0.0, 0.0, 0.0)
        others: Sequence[RobotBox] = [replace(self._box, pose=p) for p in poses.values()]
        self.last_pose = own
        return self.renderer.jpeg(own, others)


def fleet_cameras(
    names: Sequence[str],
    poses: Callable[[float], Mapping[str, Pose2D]],
    world: FpvWorld,
    intrinsics: Intrinsics = DEFAULT_INTRINSICS,
    mounts: Mapping[str, CameraMount] | None = None,
    box: RobotBox | None = None,
) -> dict[str, FpvCamera]:
    """One camera per robot, all sharing one painted floor (painted once, ~1 s)."""
    floor = FloorTexture(world)
    mounts = mounts or {}
    return {
        name: FpvCamera(
            name,
            FpvRenderer(floor, intrinsics, mounts.get(name, DEFAULT_MOUNT), seed=i),
            poses,
            box,
        )
        for i, name in enumerate(names)
    }


def write_calibration(path: Path, intrinsics: Intrinsics = DEFAULT_INTRINSICS) -> Path:
    """Write a simulated camera's calibration file (what `camera_calibration` points at)."""
    model = CameraModel(intrinsics.matrix, intrinsics.dist, intrinsics.width, intrinsics.height)
    model.save(path)
    return path
