"""The video relay over real sockets: cameras simulated over HTTP, viewers python-socketio clients."""

from __future__ import annotations

import asyncio
import math
import time
from pathlib import Path

import numpy as np
import pytest

from arena.bus import POSES
from arena.config import CameraOffset
from arena.hub.camera_info import stream_intrinsics
from arena.hub.relay import StreamStatus
from arena.model.pose_history import PoseHistory
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena.sim.ipwebcam.server import StreamStyle
from arena.vision.camera_model import CameraModel
from tests.polling import eventually
from tests.relay_kit import cameras, relay_hub, robot, video_url, write_calibration


async def test_one_pull_per_robot_whatever_the_viewers_and_it_stops_with_the_last() -> None:
    async with cameras(2) as (cam1, cam2):
        robots = [robot("r1", video_url(cam1)), robot("r2", video_url(cam2))]
        async with relay_hub(robots) as hub:
            assert cam1.connections == cam2.connections == 0  # nobody watches: nothing pulled
            viewers = [await hub.viewer("r1") for _ in range(3)]
            viewers += [await hub.viewer("r2"), await hub.viewer("r1", "r2")]
            await eventually(lambda: all(len(v.frames) >= 3 for v in viewers), 5)
            assert (cam1.connections, cam2.connections) == (1, 1)
            assert (cam1.watching, cam2.watching) == (1, 1)
            assert hub.relay.stats()["r1"]["viewers"] == 4

            for viewer in viewers[:4]:  # r1 still has the last viewer, r2 too
                await viewer.client.disconnect()
            await asyncio.sleep(0.2)
            assert (cam1.watching, cam2.watching) == (1, 1)
            await viewers[4].client.disconnect()
            await eventually(lambda: (cam1.watching, cam2.watching) == (0, 0), 5)
            assert not hub.relay.stats()["r1"]["pulling"]

            again = await hub.viewer("r1")  # a new watcher starts a new pull
            await eventually(lambda: len(again.frames) >= 1, 5)
            assert (cam1.connections, cam2.connections) == (2, 1)


async def test_jpeg_bytes_arrive_byte_identical_with_their_size() -> None:
    async with cameras(1) as (cam,):
        served = set(cam._frame(i) for i in range(8))
        async with relay_hub([robot("r1", video_url(cam))]) as hub:
            viewer = await hub.viewer("r1")
            await eventually(lambda: len(viewer.frames) >= 10, 5)
    for header, data, _ in viewer.frames:
        assert isinstance(data, bytes) and data in served
        assert (header["width"], header["height"]) == (320, 240)
    assert viewer.seqs("r1") == sorted(viewer.seqs("r1"))


async def test_one_frame_in_flight_a_silent_client_waits_for_the_timeout_a_fast_one_gets_all() -> (
    None
):
    async with (
        cameras(1, fps=20) as (cam,),
        relay_hub([robot("r1", video_url(cam))], ack_timeout_s=1.5) as hub,
    ):
        fast = await hub.viewer("r1")
        silent = await hub.viewer("r1", ack=False)
        await eventually(lambda: len(silent.frames) == 1, 5)
        first = silent.frames[0][2]
        await asyncio.sleep(1.0)
        assert len(silent.frames) == 1  # no ack: nothing more before the timeout
        await eventually(lambda: len(silent.frames) == 2, 3)
        waited = silent.frames[1][2] - first
        assert 1.45 <= waited <= 2.5  # released by the timeout
    seqs = fast.seqs("r1")
    assert len(seqs) >= 20
    # The acking client gets (nearly) every frame the camera sent, never one twice.
    assert len(set(seqs)) == len(seqs)
    assert len(seqs) >= 0.9 * (seqs[-1] - seqs[0] + 1)


async def test_the_stamped_pose_is_the_history_interpolated_at_capture_time() -> None:
    latency = 0.05
    async with cameras(1, fps=20, style=StreamStyle(stamps=False)) as (cam,):  # as the phone app
        r1 = robot("r1", video_url(cam), camera_latency_s=latency)
        async with relay_hub([r1]) as hub:
            reference = PoseHistory()

            async def drive() -> None:
                """Publish a turning robot's tracked pose at 50 Hz, as the tracker would."""
                while True:
                    t = time.monotonic()
                    pose = Pose2D(0.3 * math.sin(t), 0.2 * math.cos(t), math.fmod(2.0 * t, 6.0) - 3)
                    reference.add(t, pose)
                    hub.bus.publish(POSES, RobotPose("r1", 21, pose, t, PoseSource.CAMERA))
                    await asyncio.sleep(0.02)

            driver = asyncio.create_task(drive())
            await asyncio.sleep(0.3)  # some history first
            viewer = await hub.viewer("r1")
            await eventually(lambda: len(viewer.frames) >= 10, 5)
            driver.cancel()
    received = time.monotonic()
    for header, _, _ in viewer.frames:
        assert header["t"] < received - latency
        assert latency <= header["age_s"] < received - header["t"]  # capture to sent
        expected = reference.at(header["t"])
        assert expected is not None
        got = header["pose"]
        assert (got["x"], got["y"], got["yaw"]) == pytest.approx(
            (expected.x, expected.y, expected.yaw), abs=1e-12
        )


async def test_a_camera_stamped_frame_is_relayed_with_its_own_capture_time() -> None:
    stamps: set[float] = set()
    on_frame = lambda i, t: stamps.add(round(t, 6))  # noqa: E731
    async with cameras(1, fps=20, on_frame=on_frame) as (cam,):
        r1 = robot("r1", video_url(cam), camera_latency_s=0.05)
        async with relay_hub([r1]) as hub:
            hub.bus.publish(
                POSES, RobotPose("r1", 21, Pose2D(0.1, 0.2, 0.3), 0.0, PoseSource.CAMERA)
            )
            viewer = await hub.viewer("r1")
            await eventually(lambda: len(viewer.frames) >= 3, 5)
    assert all(header["t"] in stamps for header, _, _ in viewer.frames)  # not minus the latency


async def test_a_frame_without_pose_history_carries_null_and_stale_poses_are_not_history() -> None:
    async with cameras(1) as (cam,), relay_hub([robot("r1", video_url(cam))]) as hub:
        pose = RobotPose("r1", 21, Pose2D(1, 2, 0), time.monotonic(), PoseSource.CAMERA, stale=True)
        hub.bus.publish(POSES, pose)
        viewer = await hub.viewer("r1")
        await eventually(lambda: len(viewer.frames) >= 2, 5)
    assert all(header["pose"] is None for header, _, _ in viewer.frames)


async def test_a_camera_that_goes_away_is_reported_and_the_relay_reconnects() -> None:
    async with cameras(1) as (cam,), relay_hub([robot("r1", video_url(cam))]) as hub:
        viewer = await hub.viewer("r1")
        await eventually(lambda: len(viewer.frames) >= 2, 5)
        port = cam.port
        await cam.stop()
        offline = await eventually(
            lambda: [v for v in viewer.videos if v["status"] == "offline"], 6
        )
        assert offline[0]["robot"] == "r1" and offline[0]["reason"]
        assert offline[0]["hint"].startswith("the phone"), offline[0]
        count = len(viewer.frames)
        await cam.start(port)  # the phone is back
        await eventually(lambda: len(viewer.frames) >= count + 2, 10)
        assert viewer.videos[-1]["status"] == "streaming"
        assert cam.connections == 2
        seqs = viewer.seqs("r1")
        assert seqs == sorted(seqs)  # numbering goes on across the reconnect


async def test_a_camera_that_stops_sending_without_closing_is_stalled_then_streaming() -> None:
    async with cameras(1) as (cam,), relay_hub([robot("r1", video_url(cam))]) as hub:
        viewer = await hub.viewer("r1")
        await eventually(lambda: len(viewer.frames) >= 2, 5)
        cam.pause()  # the stream stays open and says nothing
        stalled = await eventually(
            lambda: [v for v in viewer.videos if v["status"] == StreamStatus.STALLED], 5
        )
        assert stalled[0]["reason"] == "no frame for more than 1 s"
        assert stalled[0]["hint"].startswith("the phone")
        assert cam.watching == 1 and cam.connections == 1
        count = len(viewer.frames)
        cam.resume()
        await eventually(lambda: len(viewer.frames) > count, 5)
        await eventually(lambda: viewer.videos[-1]["status"] == "streaming", 5)
        assert cam.connections == 1  # the same connection all along


async def test_camera_info_has_the_intrinsics_scaled_to_the_stream(tmp_path: Path) -> None:
    calibration = write_calibration(tmp_path / "phone.yaml", 640, 480)
    async with cameras(2) as (cam, cam_wide):
        robots = [
            robot(
                "r1",
                video_url(cam),
                camera_calibration=calibration,
                camera_offset_m=CameraOffset(forward=0.02, right=-0.01, up=0.05),
                camera_pitch_rad=0.1,
            ),
            robot("r2", video_url(cam_wide)),
            robot("r3", None),
        ]
        async with relay_hub(robots) as hub:
            viewer = await hub.viewer("r1", "r2", "r3")
            await eventually(lambda: len({h["robot"] for h, _, _ in viewer.frames}) == 2, 5)
            await eventually(
                lambda: any(v["status"] == StreamStatus.NO_CAMERA for v in viewer.videos), 5
            )
            assert hub.relay.stats()["r3"]["pulling"] is False
            # An aspect ratio the calibration does not have gets no intrinsics, with the reason.
            other = hub.relay.camera_info("r1", 640, 360)
    infos = {info["robot"]: info for info in viewer.infos}
    assert set(infos) == {"r1", "r2"}
    info = infos["r1"]
    assert (info["width"], info["height"]) == (320, 240)  # the stream's size, not the file's
    expected = CameraModel.load(calibration).for_size(320, 240)
    got = info["intrinsics"]
    assert (got["fx"], got["fy"], got["cx"], got["cy"]) == pytest.approx(
        (expected.matrix[0, 0], expected.matrix[1, 1], expected.matrix[0, 2], expected.matrix[1, 2])
    )
    assert got["fx"] == pytest.approx(0.9 * 640 / 2)
    assert got["cx"] == pytest.approx((640 / 2 - 3 + 0.5) / 2 - 0.5)
    assert [got["dist"][k] for k in ("k1", "k2", "p1", "p2", "k3")] == pytest.approx(
        [0.1, -0.05, 0.001, 0.002, 0.01]
    )
    assert (got["width"], got["height"]) == (320, 240)
    assert info["mount"] == {"forward": 0.02, "right": -0.01, "height": 0.1 + 0.05, "pitch": 0.1}
    assert infos["r2"]["intrinsics"] is None and "no camera_calibration" in infos["r2"]["reason"]
    assert other["intrinsics"] is None and "aspect ratio" in other["reason"]


def test_stream_intrinsics_project_like_the_calibration_scaled(tmp_path: Path) -> None:
    model = CameraModel.load(write_calibration(tmp_path / "c.yaml", 1280, 960))
    intr = stream_intrinsics(model, 640, 480)
    # A pixel centre of the full-size image maps to the same point of the half-size one.
    full = model.matrix @ np.array([0.1, -0.2, 1.0])
    half = intr.matrix @ np.array([0.1, -0.2, 1.0])
    assert (half[:2] + 0.5) == pytest.approx((full[:2] + 0.5) / 2)


async def test_watching_an_unknown_robot_is_refused() -> None:
    async with relay_hub([robot("r1", None)]) as hub:
        with pytest.raises(ValueError, match="no robot named 'r9'"):
            hub.relay.watch("r9", "sid", "/viewer")


@pytest.mark.slow
async def test_a_client_that_stops_reading_gets_nothing_queued_while_a_reader_keeps_up() -> None:
    import aiohttp

    from arena.hub.engineio_compat import backlog
    from tests.relay_kit import NAMESPACE

    async with (
        cameras(1, fps=30) as (cam,),
        relay_hub([robot("r1", video_url(cam))], ack_timeout_s=0.2) as hub,
        aiohttp.ClientSession() as http,
    ):
        reader = await hub.viewer("r1")
        # A raw engine.io websocket that watches r1 and then never reads again.
        stalled = await http.ws_connect(
            str(hub.server.make_url("/socket.io/?EIO=4&transport=websocket"))
        )
        assert (await stalled.receive_str()).startswith("0")
        await stalled.send_str(f'40{NAMESPACE},{{"robots": ["r1"]}}')
        sid = await eventually(
            lambda: next(
                iter(set(hub.namespace.unwatch) - {reader.client.get_sid(NAMESPACE)}), None
            ),
            5,
        )
        # Fill its socket buffers and its queue on the server with other messages.
        payload = "x" * 1_000_000
        while backlog(hub.sio, sid, NAMESPACE) < 8:
            await hub.sio.emit("big", payload, to=sid, namespace=NAMESPACE)
            await asyncio.sleep(0.01)
        queued = backlog(hub.sio, sid, NAMESPACE)
        count = len(reader.frames)
        await asyncio.sleep(2.0)  # ten ack timeouts of the stalled client
        assert backlog(hub.sio, sid, NAMESPACE) <= queued  # no frame was queued behind them
        assert hub.relay.stats()["r1"]["skipped"] > 0
        assert len(reader.frames) - count >= 30  # the reader still gets its frames
        await stalled.close()


def test_every_source_status_is_one_the_relay_tells_its_viewers() -> None:
    from arena.vision.frames import SourceStatus

    assert {StreamStatus(s.value) for s in SourceStatus} <= set(StreamStatus)
