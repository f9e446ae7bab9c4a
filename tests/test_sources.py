"""HTTP frame sources against the real IP Webcam simulator on 127.0.0.1."""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import math
import socket
import time
from collections.abc import Callable

import cv2
import numpy as np
import pytest
from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.model.backoff import Backoff
from arena.sim.ipwebcam.server import IpWebcamSim, StreamStyle
from arena.vision.frames import LatestFrame, SourceStatus
from arena.vision.sources_http import MjpegSource, ShotSource, shot_url
from tests.camera_kit import take_frames
from tests.polling import eventually


def _jpegs(count: int = 5) -> list[bytes]:
    out = []
    for i in range(count):
        image = np.full((48, 64, 3), i * 40, np.uint8)
        cv2.putText(image, str(i), (10, 40), cv2.FONT_HERSHEY_SIMPLEX, 1.2, (255, 255, 255), 2)
        out.append(cv2.imencode(".jpg", image)[1].tobytes())
    return out


JPEGS = _jpegs()


def _sim(**kwargs) -> IpWebcamSim:
    return IpWebcamSim(JPEGS, **{"fps": 100.0, **kwargs})


@pytest.mark.parametrize(
    "style",
    [
        StreamStyle(),
        StreamStyle(content_length=False),
        StreamStyle(dashes=False, chunk_bytes=500),
        StreamStyle(content_length=False, dashes=False, chunk_bytes=97),
    ],
)
async def test_mjpeg_stream_yields_the_served_jpegs_in_order(style: StreamStyle) -> None:
    served: list[
        int
    ] = []  # a loaded machine makes the simulated phone skip frames, as a phone does
    async with _sim(style=style, on_frame=lambda index, t: served.append(index)) as sim:
        source = MjpegSource(sim.url + "/video")
        frames = await take_frames(source, 8)
    assert [f.seq for f in frames] == list(range(1, 9))
    assert [f.data for f in frames] == [JPEGS[index % len(JPEGS)] for index in served[:8]]
    assert all(b.t >= a.t for a, b in itertools.pairwise(frames))
    assert source.status == SourceStatus.STREAMING
    assert source.bad_parts == 0


async def test_a_stream_dropped_mid_way_is_reconnected() -> None:
    async with _sim(drop_after=3) as sim:
        source = MjpegSource(sim.url + "/video", backoff=Backoff(0.01, 0.05))
        hints: set[str] = set()
        source.on_status = lambda src: hints.add(src.hint)
        frames = await take_frames(source, 10)
        assert sim.connections >= 4
    assert len(frames) == 10
    assert source.reconnects >= 3
    assert hints - {""} <= {
        "the phone stopped its video stream",
        "the phone closed the video stream",
    }
    assert hints - {""}, "no drop was told in words"


async def _silent_server() -> tuple[asyncio.Server, int]:
    """Accepts connections and never says a word (a phone whose app hangs)."""

    async def hang(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        with contextlib.suppress(Exception):
            await reader.read(-1)
        writer.close()

    server = await asyncio.start_server(hang, "127.0.0.1", 0)
    return server, server.sockets[0].getsockname()[1]


async def _watch_offline(source, until: Callable[[], bool]) -> LatestFrame:
    """Run `source` until `until()` holds (a condition, not a guess at how long that takes)."""
    latest = LatestFrame(source)
    await latest.start()
    try:
        await eventually(until, timeout_s=30)
    finally:
        await latest.stop()
    return latest


async def test_a_camera_that_never_answers_is_offline_and_retried_with_backoff() -> None:
    server, port = await _silent_server()
    try:
        source = MjpegSource(
            f"http://127.0.0.1:{port}/video", read_timeout=0.15, backoff=Backoff(0.05, 0.2)
        )
        started = time.monotonic()
        latest = await _watch_offline(source, lambda: source.reconnects >= 3)
        elapsed = time.monotonic() - started
    finally:
        server.close()
    assert latest.received == 0
    assert source.status == SourceStatus.OFFLINE
    assert source.hint == "the phone stopped sending video (Wi-Fi or battery?)"
    # Each attempt waits out the read timeout plus a growing delay (0.05, 0.1, then 0.2 s): the
    # third retry comes no sooner than that (a loaded machine only makes it later).
    assert elapsed >= 3 * 0.15 + 0.05 + 0.1 - 0.01


async def test_refused_connection_is_offline_and_recovers_when_the_camera_appears() -> None:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    source = MjpegSource(f"http://127.0.0.1:{port}/video", backoff=Backoff(0.02, 0.05))
    latest = LatestFrame(source)
    await latest.start()
    try:
        await eventually(lambda: source.reconnects >= 2, timeout_s=30)
        assert source.status == SourceStatus.OFFLINE
        assert source.hint.startswith("the phone cannot be reached"), source.error
        sim = IpWebcamSim(JPEGS, fps=50.0)
        await sim.start(port=port)
        try:
            async with asyncio.timeout(30):
                frame = await latest.get()
            assert frame is not None and frame.data in JPEGS
            assert source.status == SourceStatus.STREAMING
            assert source.error == source.hint == ""
        finally:
            await sim.stop()
    finally:
        await latest.stop()


async def test_wrong_content_type_and_http_errors_are_reported_offline() -> None:
    async def plain(request: web.Request) -> web.Response:
        return web.Response(text="hello")

    app = web.Application()
    app.router.add_get("/video", plain)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    port = server.port
    try:
        cases = (
            ("/video", "not a multipart", "the phone sent video that cannot be read"),
            ("/missing", "HTTP 404", "the phone's camera app refused the video"),
        )
        for path, expected, hint in cases:
            source = MjpegSource(f"http://127.0.0.1:{port}{path}", backoff=Backoff(0.05, 0.05))
            await _watch_offline(source, lambda source=source: source.reconnects >= 1)
            assert source.status == SourceStatus.OFFLINE
            assert expected in source.error and source.hint == hint
    finally:
        await server.close()


async def test_shot_polling_fetches_current_jpegs_at_the_configured_rate() -> None:
    async with _sim() as sim:
        source = ShotSource(sim.url + "/video", fps=20.0)
        assert source.url == sim.url + "/shot.jpg"
        started = time.monotonic()
        frames = await take_frames(source, 5)
        elapsed = time.monotonic() - started
    assert all(f.data in JPEGS for f in frames)
    assert elapsed >= 4 / 20.0 - 0.01


def test_shot_url_derivation() -> None:
    assert shot_url("http://10.0.0.5:8080/video") == "http://10.0.0.5:8080/shot.jpg"
    assert shot_url("http://10.0.0.5:8080") == "http://10.0.0.5:8080/shot.jpg"
    assert shot_url("http://10.0.0.5:8080/photo.jpg") == "http://10.0.0.5:8080/photo.jpg"


async def test_latest_frame_wins_for_a_slow_consumer() -> None:
    async with _sim(fps=200.0) as sim:
        latest = LatestFrame(MjpegSource(sim.url + "/video"))
        await latest.start()
        taken = []
        try:
            for _ in range(5):
                frame = await latest.get()
                taken.append(frame.seq)
                seen = latest.received  # a consumer slower than the camera: 4 frames a take
                await eventually(lambda seen=seen: latest.received >= seen + 4, timeout_s=30)
        finally:
            await latest.stop()
    assert latest.dropped > 10
    assert latest.received - latest.dropped - len(taken) in (0, 1)  # at most one pending
    assert all(b - a > 1 for a, b in itertools.pairwise(taken))


def test_backoff_doubles_up_to_a_ceiling_and_resets() -> None:
    backoff = Backoff(0.25, 1.0)
    assert [backoff.next_delay() for _ in range(5)] == [0.25, 0.5, 1.0, 1.0, 1.0]
    backoff.reset()
    assert backoff.next_delay() == 0.25


async def test_shot_mode_rejects_non_jpeg_answers() -> None:
    async def html(request: web.Request) -> web.Response:
        return web.Response(text="<html>login required</html>", content_type="text/html")

    app = web.Application()
    app.router.add_get("/shot.jpg", html)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    port = server.port
    try:
        source = ShotSource(f"http://127.0.0.1:{port}/video", backoff=Backoff(0.02, 0.05))
        latest = await _watch_offline(source, lambda: source.reconnects >= 1)
    finally:
        await server.close()
    assert latest.received == 0
    assert source.status == SourceStatus.OFFLINE
    assert "not a JPEG" in source.error


def test_simulator_command_refuses_a_folder_without_frames(tmp_path) -> None:
    from arena.sim.ipwebcam.server import main

    with pytest.raises(SystemExit) as raised:
        main([str(tmp_path)])
    assert raised.value.code == 2


async def test_a_camera_stamp_on_the_server_clock_is_the_capture_time_any_other_is_not() -> None:
    now = time.monotonic()
    stamps = [f"{now - 0.05:.6f}", "1712345678.123456", "garbage", f"{now + 5:.6f}", ""]
    jpeg = JPEGS[0]

    async def video(request: web.Request) -> web.StreamResponse:
        response = web.StreamResponse()
        response.headers["Content-Type"] = "multipart/x-mixed-replace;boundary=stampedparts"
        await response.prepare(request)
        for stamp in stamps:
            head = f"--stampedparts\r\nContent-Type: image/jpeg\r\nX-Timestamp: {stamp}\r\n\r\n"
            await response.write(head.encode() + jpeg + b"\r\n")
        await asyncio.sleep(5)
        return response

    async def shot(request: web.Request) -> web.Response:
        headers = {"X-Timestamp": f"{time.monotonic() - 0.2:.6f}"}
        return web.Response(body=jpeg, content_type="image/jpeg", headers=headers)

    app = web.Application()
    app.router.add_get("/video", video)
    app.router.add_get("/shot.jpg", shot)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    try:
        frames = await take_frames(MjpegSource(f"http://127.0.0.1:{server.port}/video"), 5)
        shots = await take_frames(ShotSource(f"http://127.0.0.1:{server.port}/video"), 1)
    finally:
        await server.close()
    assert [f.stamped for f in frames] == [True, False, False, False, False]
    assert frames[0].t == pytest.approx(now - 0.05, abs=1e-6)
    assert all(now <= f.t <= time.monotonic() for f in frames[1:])  # arrival times instead
    assert shots[0].stamped and time.monotonic() - shots[0].t > 0.2


async def test_an_unstamped_camera_s_frames_were_captured_its_latency_before_they_arrived() -> None:
    arrivals: list[float] = []

    def clock() -> float:
        arrivals.append(time.monotonic())
        return arrivals[-1]

    async with IpWebcamSim(JPEGS, fps=30.0, style=StreamStyle(stamps=False)) as sim:
        frames = await take_frames(MjpegSource(sim.url + "/video", clock=clock, latency_s=0.25), 3)
        shots = await take_frames(ShotSource(sim.url, clock=clock, latency_s=0.25), 2)
    assert not any(f.stamped for f in frames + shots)
    assert [f.t for f in frames + shots] == pytest.approx([t - 0.25 for t in arrivals], abs=1e-9)
    async with IpWebcamSim(JPEGS, fps=30.0) as sim:  # a stamp is the capture time as it is
        started = time.monotonic()
        stamped = await take_frames(MjpegSource(sim.url + "/video", latency_s=0.25), 2)
    assert all(f.stamped and started <= f.t <= time.monotonic() for f in stamped)
    for bad in (-0.1, 0.6, math.nan):
        with pytest.raises(ValueError, match=r"a camera latency is 0\.\.0\.5 s"):
            MjpegSource(sim.url, latency_s=bad)


async def test_the_simulated_camera_stamps_stream_parts_and_shots_with_their_capture_time() -> None:
    async with IpWebcamSim(JPEGS, fps=30.0) as sim:
        started = time.monotonic()
        frames = await take_frames(MjpegSource(sim.url + "/video"), 3)
        shots = await take_frames(ShotSource(sim.url), 2)
    assert all(f.stamped and started <= f.t <= time.monotonic() for f in frames + shots)
