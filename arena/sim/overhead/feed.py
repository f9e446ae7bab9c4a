"""A stand-in overhead camera for simulated robots: publishes each robot's true pose as a camera
pose on the bus, late and a little noisy, as the vision pipeline would (tests, demos)."""

from __future__ import annotations

import asyncio
import math
import random
import time
from collections.abc import Callable, Mapping

from arena.bus import CAMERA_POSES, Bus
from arena.model.types import CameraPose, Pose2D
from arena.tasks import start_task, stop_tasks


class CameraFeed:
    """Every 1/fps s, capture `truth()` and publish it `latency_s` later with its capture time."""

    def __init__(
        self,
        bus: Bus,
        truth: Callable[[], Mapping[str, tuple[int, Pose2D]]],
        fps: float = 30.0,
        latency_s: float = 0.06,
        noise_m: float = 0.0005,
        seed: int = 0,
    ) -> None:
        """`truth()` gives robot name -> (marker id, true pose); hidden robots are left out."""
        self.bus = bus
        self.truth = truth
        self.period = 1.0 / fps
        self.latency_s = latency_s
        self.noise_m = noise_m
        self.hidden: set[str] = set()  # robots whose marker the camera does not see
        self._rng = random.Random(seed)
        self._task: asyncio.Task[None] | None = None
        self.frame = 0

    def start(self) -> None:
        """Begin capturing."""
        if self._task is None:
            self._task = start_task(self._run(), "sim camera feed")

    async def close(self) -> None:
        """Stop capturing; frames still in flight are dropped."""
        await stop_tasks(self._task)
        self._task = None

    async def _run(self) -> None:
        """Capture at a steady pace."""
        loop = asyncio.get_running_loop()
        next_at = time.monotonic()
        while True:
            captured = time.monotonic()
            self.frame += 1
            poses = [
                self._measure(name, marker, pose, captured)
                for name, (marker, pose) in self.truth().items()
                if name not in self.hidden
            ]
            loop.call_later(self.latency_s, self._publish, poses)
            next_at += self.period
            await asyncio.sleep(max(0.0, next_at - time.monotonic()))

    def _measure(self, name: str, marker: int, pose: Pose2D, captured: float) -> CameraPose:
        """A noisy camera pose of one robot."""
        noisy = Pose2D(
            pose.x + self._rng.gauss(0.0, self.noise_m),
            pose.y + self._rng.gauss(0.0, self.noise_m),
            math.remainder(pose.yaw + self._rng.gauss(0.0, 0.003), 2 * math.pi),
        )
        return CameraPose(name, marker, noisy, captured, self.frame, "sim")

    def _publish(self, poses: list[CameraPose]) -> None:
        """Deliver one frame's poses (none once the feed is closed)."""
        if self._task is None:
            return
        for pose in poses:
            self.bus.publish(CAMERA_POSES, pose)
