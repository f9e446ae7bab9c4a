"""A simulated phone's constant latency, sent from a process of its own, over real HTTP."""

from __future__ import annotations

import asyncio
import os
import resource
import sys
import time
from collections.abc import Callable
from functools import partial

import aiohttp
import pytest

from arena.sim.ipwebcam.relayed import RelayedCamera, RelayedCapture
from arena.sim.ipwebcam.server import IpWebcamSim, StreamStyle
from arena.vision.frames import Frame
from arena.vision.sources_http import MjpegSource
from tests.camera_kit import take_frames
from tests.polling import eventually
from tests.test_ipwebcam_live import JPEGS, Counter

LATENCY_S = 0.1
UNSTAMPED = StreamStyle(stamps=False)  # as the phone app


def _stamped_upstream(
    captured: dict[bytes, float], produce: Callable[[float], bytes] | None = None
) -> IpWebcamSim:
    """The rendering camera: stamps each frame with its capture time, kept by its JPEG."""
    return IpWebcamSim.live(
        produce or Counter(),
        fps=20.0,
        on_frame=lambda seq, t: captured.__setitem__(JPEGS[(seq - 1) % len(JPEGS)], t),
    )


def _captured(captured: dict[bytes, float], frame: Frame) -> float:
    """When the frame was captured (its JPEG identifies it)."""
    assert frame.data is not None
    return captured[frame.data]


async def test_a_phone_process_sends_each_frame_its_latency_after_capture_unstamped() -> None:
    captured: dict[bytes, float] = {}
    async with (
        _stamped_upstream(captured) as upstream,
        RelayedCamera(upstream.url, LATENCY_S) as phone,
    ):
        # The reader stamps each frame with the kernel's receive time (arena.vision.arrivals).
        frames = await take_frames(MjpegSource(phone.url + "/video"), 10, limit_s=20.0)
        rendering = upstream.capture
        assert rendering is not None
        await eventually(lambda: rendering.viewers == 0)  # it stops reading, too
    assert not any(f.stamped for f in frames)
    delays = [f.t - _captured(captured, f) for f in frames]
    assert all(LATENCY_S <= d < LATENCY_S + 0.1 for d in delays), delays


@pytest.mark.skipif(sys.platform != "linux", reason="a real-time priority is Linux's")
async def test_the_phone_process_runs_first_where_it_may() -> None:
    async with RelayedCamera("http://127.0.0.1:9", LATENCY_S) as phone:
        assert phone.pid is not None
        policy = os.sched_getscheduler(phone.pid)
    may = os.geteuid() == 0 or resource.getrlimit(resource.RLIMIT_RTPRIO)[0] > 0
    assert policy == (os.SCHED_RR if may else os.SCHED_OTHER)


async def test_a_phone_process_passes_the_stamps_on_when_asked_and_answers_shots() -> None:
    captured: dict[bytes, float] = {}
    async with (
        _stamped_upstream(captured) as upstream,
        RelayedCamera(upstream.url, LATENCY_S, stamps=True) as phone,
    ):
        frames = await take_frames(MjpegSource(phone.url + "/video"), 3, limit_s=20.0)
        async with aiohttp.ClientSession() as http, http.get(phone.url + "/shot.jpg") as shot:
            assert shot.status == 200 and shot.content_type == "image/jpeg"
            assert (await shot.read()) in JPEGS
    assert all(f.stamped and f.t == pytest.approx(_captured(captured, f), abs=2e-6) for f in frames)


async def test_a_frame_that_comes_after_its_time_is_dropped_not_sent_late() -> None:
    """Rendered in 30 ms, a frame due 10 ms after capture never goes; with 0.2 s it does."""
    counter = Counter()

    def slow(t: float) -> bytes:
        time.sleep(0.03)
        return counter(t)

    captured: dict[bytes, float] = {}
    async with _stamped_upstream(captured, slow) as upstream:
        for latency, sent in ((0.01, False), (0.2, True)):
            capture = RelayedCapture(upstream.url, latency)
            async with IpWebcamSim.relayed(capture, style=UNSTAMPED) as phone:
                reading = asyncio.ensure_future(take_frames(MjpegSource(phone.url + "/video"), 2))
                if sent:
                    frames = await reading
                    assert all(f.t - _captured(captured, f) >= latency for f in frames)
                    assert capture.late == 0
                else:
                    await eventually(partial(getattr, capture, "late"), until=lambda n: n >= 3)
                    assert capture.produced == 0 and not reading.done()
                    reading.cancel()
                    with pytest.raises(asyncio.CancelledError):
                        await reading


async def test_a_phone_of_no_latency_sends_each_frame_as_it_comes() -> None:
    captured: dict[bytes, float] = {}
    async with _stamped_upstream(captured) as upstream:
        capture = RelayedCapture(upstream.url, 0.0)
        async with IpWebcamSim.relayed(capture, style=UNSTAMPED) as phone:
            frames = await take_frames(MjpegSource(phone.url + "/video"), 3, limit_s=20.0)
    assert capture.late == 0 and len(frames) == 3
