"""The IP Webcam simulator serving live first-person cameras over real HTTP on 127.0.0.1."""

from __future__ import annotations

import asyncio
import math
import time

import aiohttp
import cv2
import numpy as np
import pytest
from pydroid_ipcam import PyDroidIPCam
from pydroid_ipcam.exceptions import PyDroidIPCamException

from arena.model.backoff import Backoff
from arena.model.fpv import camera_centre, project_world_points
from arena.model.types import Pose2D
from arena.sim.fpv.camera import fleet_cameras
from arena.sim.fpv.world import DEFAULT_INTRINSICS, DEFAULT_MOUNT, DEMO_LANDMARKS, DEMO_WORLD
from arena.sim.ipwebcam.server import IpWebcamSim
from arena.vision.mjpeg import jpeg_size
from arena.vision.sources_http import MjpegSource
from tests.camera_kit import take_frames

RED = next(lm for lm in DEMO_LANDMARKS if lm.name == "red-disc")


def _numbered_jpegs(count: int) -> list[bytes]:
    out = []
    for i in range(count):
        image = np.full((48, 64, 3), (i * 37) % 256, np.uint8)
        cv2.putText(image, str(i), (4, 40), cv2.FONT_HERSHEY_SIMPLEX, 1.0, (255, 255, 255), 2)
        out.append(cv2.imencode(".jpg", image)[1].tobytes())
    return out


JPEGS = _numbered_jpegs(400)


class Counter:
    """A live producer handing out numbered frames, counting its calls."""

    def __init__(self, fail_first: int = 0) -> None:
        self.calls = 0
        self.fail_first = fail_first

    def __call__(self, t: float) -> bytes:
        self.calls += 1
        if self.calls <= self.fail_first:
            raise RuntimeError("renderer not ready")
        return JPEGS[(self.calls - 1) % len(JPEGS)]


def _red_pixels(jpeg: bytes) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    b, g, r = (image[..., i].astype(int) for i in range(3))
    return (r > 150) & (r > g + 80) & (r > b + 80)


async def test_a_live_first_person_camera_follows_its_robot_over_mjpeg() -> None:
    # The robot faces the red disc 0.4 m ahead; another robot stands far to the side.
    yaw = 0.0
    cam = camera_centre(Pose2D(0.0, 0.0, yaw), DEFAULT_MOUNT)
    facing = Pose2D(RED.x - 0.4 - cam[0], RED.y - cam[1], yaw)
    poses = {"r1": facing, "r2": Pose2D(-1.0, 0.6, 0.0)}
    cameras = fleet_cameras(["r1", "r2"], lambda t: poses, DEMO_WORLD)
    async with IpWebcamSim.live(cameras["r1"], fps=20.0) as sim:
        frames = await take_frames(MjpegSource(sim.url + "/video"), 3, limit_s=10.0)
        assert jpeg_size(frames[-1].data) == (640, 480)
        red = _red_pixels(frames[-1].data)
        ys, xs = np.nonzero(red)
        assert red.sum() > 300
        centre = project_world_points(np.array([[RED.x, RED.y, 0.0]]), facing, DEFAULT_MOUNT,
                                      DEFAULT_INTRINSICS)[0]  # fmt: skip
        assert abs(xs.mean() - centre[0]) < 3 and abs(ys.mean() - centre[1]) < 6
        # Turned away, the next frames no longer show it.
        poses["r1"] = Pose2D(facing.x, facing.y, math.pi)
        later = await take_frames(MjpegSource(sim.url + "/video"), 3, limit_s=10.0)
        assert _red_pixels(later[-1].data).sum() == 0
        assert cameras["r1"].last_pose == poses["r1"]


async def test_one_capture_is_shared_by_every_viewer_and_stops_without_them() -> None:
    producer = Counter()
    async with IpWebcamSim.live(producer, fps=25.0) as sim:
        first, second = MjpegSource(sim.url + "/video"), MjpegSource(sim.url + "/video")
        started = time.monotonic()
        a, b = await asyncio.gather(take_frames(first, 20, 10.0), take_frames(second, 20, 10.0))
        elapsed = time.monotonic() - started
        # Both saw the same frames, produced once each, at the frame rate.
        assert {f.data for f in a} & {f.data for f in b}
        assert producer.calls <= 25.0 * elapsed + 3
        await asyncio.sleep(0.2)  # the viewers are gone: the capture stops
        calls = producer.calls
        assert sim.capture is not None and sim.capture.viewers == 0
        await asyncio.sleep(0.3)
        assert producer.calls == calls


async def test_frames_are_published_their_latency_after_capture_and_stamped_with_it() -> None:
    captured: dict[int, float] = {}
    arrived: list[float] = []

    def clock() -> float:  # the source stamps each frame as it arrives
        arrived.append(time.monotonic())
        return arrived[-1]

    sim = IpWebcamSim.live(Counter(), fps=20.0, latency_s=0.2,
                           on_frame=lambda seq, t: captured.__setitem__(seq, t))  # fmt: skip
    async with sim:
        frames = await take_frames(MjpegSource(sim.url + "/video", clock=clock), 10, limit_s=10.0)
    capture_times = [captured[JPEGS.index(f.data) + 1] for f in frames]
    delays = [a - c for a, c in zip(arrived, capture_times, strict=True)]
    assert all(0.2 <= d < 0.3 for d in delays), delays
    # The X-Timestamp header carried each frame's capture time to the source.
    assert all(f.stamped for f in frames)
    assert [round(f.t, 6) for f in frames] == [round(c, 6) for c in capture_times]


async def test_a_viewer_that_stops_reading_slows_no_one_else() -> None:
    rng = np.random.default_rng(0)
    noise = [rng.integers(0, 256, (480, 640, 3), dtype=np.uint8) for _ in range(3)]
    big = [cv2.imencode(".jpg", n, [cv2.IMWRITE_JPEG_QUALITY, 95])[1].tobytes() for n in noise]
    calls = iter(range(10**6))
    sim = IpWebcamSim.live(lambda t: big[next(calls) % 3], fps=30.0)
    async with sim:
        _, writer = await asyncio.open_connection("127.0.0.1", sim.port)
        writer.write(b"GET /video HTTP/1.1\r\nHost: x\r\n\r\n")  # and never read
        await writer.drain()
        try:
            await asyncio.sleep(1.0)  # ~30 frames of ~500 kB: its socket buffers are full
            stalled = sim.frames_sent
            assert stalled < 25
            started = time.monotonic()
            frames = await take_frames(MjpegSource(sim.url + "/video"), 45, limit_s=10.0)
            assert time.monotonic() - started < 2.5
            assert len({f.data for f in frames}) == 3
            assert sim.frames_sent - stalled < 50  # the stalled viewer got nothing more
        finally:
            writer.close()


async def test_a_live_camera_that_drops_streams_is_reconnected() -> None:
    producer = Counter()
    async with IpWebcamSim.live(producer, fps=30.0, drop_after=3) as sim:
        source = MjpegSource(sim.url + "/video", backoff=Backoff(0.01, 0.05))
        frames = await take_frames(source, 10, limit_s=10.0)
        assert sim.connections >= 4 and source.reconnects >= 3
    seqs = [JPEGS.index(f.data) for f in frames]
    assert seqs == sorted(seqs) and len(set(seqs)) == 10  # always newer frames, never a repeat


async def test_a_failing_producer_is_retried_and_the_stream_goes_on() -> None:
    producer = Counter(fail_first=3)
    async with IpWebcamSim.live(producer, fps=30.0) as sim:
        frames = await take_frames(MjpegSource(sim.url + "/video"), 3, limit_s=10.0)
    assert [f.data for f in frames] == JPEGS[3:6]


async def test_shot_and_photo_serve_the_current_frame() -> None:
    producer = Counter()
    async with IpWebcamSim.live(producer, fps=10.0) as sim, aiohttp.ClientSession() as s:
        for path in ("/shot.jpg", "/photo.jpg"):
            async with s.get(sim.url + path) as response:
                assert response.content_type == "image/jpeg"
                assert await response.read() in JPEGS
    assert producer.calls == 2  # nobody streams: each still renders one


@pytest.mark.filterwarnings("ignore:code property is deprecated:DeprecationWarning")  # in pydroid
async def test_pydroid_ipcam_reads_status_and_changes_settings() -> None:
    async with IpWebcamSim.live(Counter(), fps=10.0) as sim, aiohttp.ClientSession() as s:
        cam = PyDroidIPCam(s, "127.0.0.1", sim.port, ssl=False)
        await cam.update()
        settings = cam.current_settings
        assert settings["video_size"] == "64x48"  # the size of the frames served
        assert settings["quality"] == 80.0 and settings["torch"] is False
        assert "orientation" in cam.enabled_settings
        assert cam.available_settings["orientation"][0] == "landscape"
        assert cam.enabled_sensors == []
        assert await cam.set_quality(55)
        assert await cam.torch(True)
        assert await cam.set_orientation("portrait")
        assert await cam.set_zoom(150)
        assert await cam.focus(False)
        await cam.update()
        after = cam.current_settings
        assert (after["quality"], after["torch"], after["orientation"]) == (55.0, True, "portrait")
        assert (after["zoom"], after["focusmode"]) == (150.0, False)  # pydroid reads "off" as False
        with pytest.raises(PyDroidIPCamException, match="400"):
            await cam.change_setting("quality", 500)
        with pytest.raises(PyDroidIPCamException, match="400"):
            await cam.change_setting("no_such_setting", "on")
        async with s.get(cam.image_url) as response:
            assert await response.read() in JPEGS
        source = MjpegSource(cam.mjpeg_url)
        assert (await take_frames(source, 1))[0].data in JPEGS


async def test_bad_settings_requests_get_a_reason() -> None:
    async with IpWebcamSim(JPEGS[:3], fps=10.0) as sim, aiohttp.ClientSession() as s:
        for path, reason in (
            ("/settings/quality", "missing value"),
            ("/settings/quality?set=abc", "integer from 1 to 100"),
            ("/settings/torch?set=maybe", "on or off"),
            ("/settings/orientation?set=sideways", "one of landscape"),
            ("/settings/quality?set=" + "9" * 100, "longer than"),
            ("/settings/launch_missiles?set=on", "unknown setting"),
        ):
            async with s.get(sim.url + path) as response:
                assert response.status == 400
                assert reason in await response.text()
        async with s.get(sim.url + "/status.json") as response:
            status = await response.json()
        assert status["curvals"]["quality"] == "80" and "avail" not in status
        assert status["video_connections"] == 0


async def test_a_stalled_sequence_camera_skips_the_frames_it_missed_rather_than_bursting() -> None:
    fps = 50.0
    sent: list[tuple[int, float]] = []
    made: list[int] = []

    def frame(index: int) -> bytes:
        made.append(index)
        if len(made) == 4:
            time.sleep(0.3)  # the phone stalls for 15 frame intervals
        return JPEGS[index % len(JPEGS)]

    sim = IpWebcamSim(frame, fps=fps, on_frame=lambda index, t: sent.append((index, t)))
    async with sim:
        await take_frames(MjpegSource(sim.url + "/video"), 16)
    start = sent[0][0]
    indices = [index - start for index, _ in sent]
    assert indices[:4] == [0, 1, 2, 3], indices
    assert indices[4] >= 3 + 10 and sim.frames_skipped >= 10, indices  # the missed frames are gone
    times = [t for _, t in sent]
    for first in range(len(times)):  # never more frames in 0.1 s than the rate allows
        assert sum(times[first] <= t < times[first] + 0.1 for t in times) <= 0.1 * fps + 2
