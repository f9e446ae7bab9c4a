"""Which pose the video relay stamps a robot's camera frame with, and when it sends it: a frame
waits for the track at its capture time (FRAME_POSES) and is stamped between the overhead frames
around it; it waits no longer than the next frame or `pose_wait_s`, and not at all for a robot the
overhead camera has not seen for a while. Frames come from a source the test feeds one by one."""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator

import pytest

from arena.bus import FRAME_POSES, POSES
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena.vision.frames import Frame, FrameSource
from tests.polling import eventually
from tests.relay_kit import jpegs, relay_hub, robot

LATENCY_S = 0.02
JPEG = jpegs(1)[0]


class FedSource(FrameSource):
    """A robot camera whose frames arrive when the test says (arrival stamped then, no X-Timestamp,
    as from the phone app)."""

    def __init__(self, url: str) -> None:
        super().__init__(url)
        self.queue: asyncio.Queue[None] = asyncio.Queue()
        self.seq = 0

    async def frames(self) -> AsyncIterator[Frame]:
        self._streaming()
        while True:
            await self.queue.get()
            self.seq += 1
            yield Frame(self.seq, time.monotonic(), JPEG)


def _pose(t: float, yaw: float) -> RobotPose:
    return RobotPose("r1", 21, Pose2D(0.0, 0.0, yaw), t, PoseSource.FUSED, seen_t=t)


async def _fed_hub(pose_wait_s: float):
    sources: list[FedSource] = []

    def factory(url: str) -> FedSource:
        sources.append(FedSource(url))
        return sources[-1]

    r1 = robot("r1", "http://127.0.0.1:9/video", camera_latency_s=LATENCY_S)
    return relay_hub([r1], source_factory=factory, pose_wait_s=pose_wait_s), sources


async def test_a_frame_waits_for_the_overhead_pose_after_its_capture_and_is_stamped_between() -> (
    None
):
    hub_context, sources = await _fed_hub(pose_wait_s=60.0)
    async with hub_context as hub:
        t0 = time.monotonic() - 2 * LATENCY_S  # the frames' capture times come after it
        hub.bus.publish(FRAME_POSES, _pose(t0, 0.0))
        # The published track, carried on by odometry: off, and must not be used.
        hub.bus.publish(POSES, _pose(t0 + 10.0, 5.0))
        viewer = await hub.viewer("r1")
        await eventually(lambda: sources, 5)
        sources[0].queue.put_nowait(None)
        await eventually(lambda: hub.relay.stats()["r1"]["waited"] == 1, 5)
        assert viewer.frames == []  # it waits for the overhead camera
        t1 = time.monotonic()
        hub.bus.publish(FRAME_POSES, _pose(t1, 0.4))
        await eventually(lambda: viewer.frames, 5)
    header = viewer.frames[0][0]
    assert t0 < header["t"] < t1
    expected = 0.4 * (header["t"] - t0) / (t1 - t0)
    assert header["pose"] == {"x": 0.0, "y": 0.0, "yaw": pytest.approx(expected, abs=1e-12)}
    assert hub.relay.stats()["r1"]["waited_out"] == 0


async def test_a_frame_whose_pose_does_not_come_goes_with_the_next_frame_or_its_wait() -> None:
    hub_context, sources = await _fed_hub(pose_wait_s=60.0)
    async with hub_context as hub:
        t0 = time.monotonic() - 2 * LATENCY_S  # the frames' capture times come after it
        hub.bus.publish(FRAME_POSES, _pose(t0, 0.0))
        hub.bus.publish(POSES, _pose(t0 + 0.4, 0.4))  # the odometry's guess on from t0
        viewer = await hub.viewer("r1")
        await eventually(lambda: sources, 5)
        sources[0].queue.put_nowait(None)
        await eventually(lambda: hub.relay.stats()["r1"]["waited"] == 1, 5)
        sources[0].queue.put_nowait(None)  # the next frame: the first goes out as it is
        await eventually(lambda: viewer.frames, 5)
        header = viewer.frames[0][0]
        assert header["seq"] == 1
        # On from the newest overhead pose towards the tracked one after the capture time.
        assert header["pose"]["yaw"] == pytest.approx(header["t"] - t0, abs=1e-12)
        stats = hub.relay.stats()["r1"]
        assert (stats["waited"], stats["waited_out"]) == (2, 1)  # the second one waits now
    short_context, sources = await _fed_hub(pose_wait_s=0.05)
    async with short_context as hub:
        hub.bus.publish(FRAME_POSES, _pose(time.monotonic(), 0.3))
        viewer = await hub.viewer("r1")
        await eventually(lambda: sources, 5)
        await asyncio.sleep(2 * LATENCY_S)
        sources[0].queue.put_nowait(None)
        await eventually(lambda: viewer.frames, 5)  # its wait ran out
        assert hub.relay.stats()["r1"]["waited_out"] == 1
        assert viewer.frames[0][0]["pose"] is None  # nothing after that overhead pose at all


async def test_no_wait_for_a_robot_unseen_for_a_while_nor_for_a_frame_already_covered() -> None:
    hub_context, sources = await _fed_hub(pose_wait_s=60.0)
    async with hub_context as hub:
        now = time.monotonic()
        hub.bus.publish(FRAME_POSES, _pose(now - 1.0, 0.0))  # lost a second ago
        hub.bus.publish(POSES, _pose(now - 0.2, 0.2))
        hub.bus.publish(POSES, _pose(now + 0.2, 0.4))  # odometry carried it on
        viewer = await hub.viewer("r1")
        await eventually(lambda: sources, 5)
        sources[0].queue.put_nowait(None)
        await eventually(lambda: viewer.frames, 5)
        header = viewer.frames[0][0]
        assert header["pose"]["yaw"] == pytest.approx(0.3 + 0.5 * (header["t"] - now), abs=1e-9)
        hub.bus.publish(FRAME_POSES, _pose(time.monotonic() + 1.0, 1.0))  # seen again, ahead
        sources[0].queue.put_nowait(None)
        await eventually(lambda: len(viewer.frames) == 2, 5)
    assert hub.relay.stats()["r1"]["waited"] == 0
