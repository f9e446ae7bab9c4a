"""A video relay on a real Socket.IO server, robot cameras simulated, viewers as real clients."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import socketio
from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.bus import FRAME_POSES, POSES, Bus
from arena.config import RobotConfig
from arena.hub.relay import CAMERA_EVENT, FRAME_EVENT, VIDEO_EVENT, VideoRelay
from arena.sim.ipwebcam.server import IpWebcamSim

NAMESPACE = "/viewer"  # stands in for /game and /operator: connect with auth {"robots": [...]}


def jpegs(count: int, width: int = 320, height: int = 240, seed: int = 0) -> list[bytes]:
    """Distinct real JPEGs of noise."""
    rng = np.random.default_rng(seed)
    frames = []
    for _ in range(count):
        image = rng.integers(0, 255, (height, width, 3), dtype=np.uint8)
        ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 70])
        assert ok
        frames.append(data.tobytes())
    return frames


def robot(name: str, camera: str | None, **fields: Any) -> RobotConfig:
    """A robot with its own camera at `camera` (an MJPEG URL)."""
    return RobotConfig(name=name, marker_id=20 + int(name[1:]), marker_size_m=0.08,
                       marker_height_m=0.1, wheel_radius_m=0.03, wheel_distance_m=0.12,
                       agent_id=int(name[1:]), camera=camera, **fields)  # fmt: skip


class ViewerNamespace(socketio.AsyncNamespace):
    """Each connection watches the robots its auth names until it disconnects."""

    def __init__(self, relay: VideoRelay) -> None:
        """Serve NAMESPACE for `relay`."""
        super().__init__(NAMESPACE)
        self.relay = relay
        self.unwatch: dict[str, list] = {}

    async def on_connect(self, sid: str, environ: dict, auth: Any = None) -> None:
        """Watch what the client asked for."""
        robots = (auth or {}).get("robots", [])
        self.unwatch[sid] = [self.relay.watch(name, sid, NAMESPACE) for name in robots]

    async def on_disconnect(self, sid: str, reason: Any = None) -> None:
        """Stop its videos."""
        for unwatch in self.unwatch.pop(sid, []):
            unwatch()


@dataclass
class Viewer:
    """A python-socketio client and what it received; `ack=False` never acknowledges a frame."""

    client: socketio.AsyncClient
    ack: bool = True
    frames: list[tuple[dict, bytes, float]] = field(default_factory=list)
    infos: list[dict] = field(default_factory=list)
    videos: list[dict] = field(default_factory=list)
    _never: asyncio.Event = field(default_factory=asyncio.Event)

    def attach(self) -> None:
        """Register the handlers."""
        self.client.on(FRAME_EVENT, self._frame, namespace=NAMESPACE)
        self.client.on(CAMERA_EVENT, self.infos.append, namespace=NAMESPACE)
        self.client.on(VIDEO_EVENT, self.videos.append, namespace=NAMESPACE)

    async def _frame(self, header: dict, data: bytes) -> bool:
        """Record a frame; return (the ack) at once, or never."""
        self.frames.append((header, data, asyncio.get_running_loop().time()))
        if not self.ack:
            await self._never.wait()
        return True

    def seqs(self, name: str) -> list[int]:
        """The frame numbers received of robot `name`."""
        return [h["seq"] for h, _, _ in self.frames if h["robot"] == name]


@dataclass
class Hub:
    """The server side of a relay test."""

    bus: Bus
    relay: VideoRelay
    server: TestServer
    sio: socketio.AsyncServer
    namespace: ViewerNamespace
    viewers: list[Viewer] = field(default_factory=list)

    async def viewer(self, *robots: str, ack: bool = True) -> Viewer:
        """A connected client watching `robots`."""
        viewer = Viewer(socketio.AsyncClient(), ack=ack)
        viewer.attach()
        await viewer.client.connect(str(self.server.make_url("/")), namespaces=[NAMESPACE],
                                    transports=["websocket"], auth={"robots": list(robots)})  # fmt: skip
        self.viewers.append(viewer)
        return viewer


@contextlib.asynccontextmanager
async def relay_hub(robots: list[RobotConfig], **relay_args: Any) -> AsyncIterator[Hub]:
    """A relay fed by a bus's POSES and FRAME_POSES, behind a Socket.IO server on loopback."""
    bus = Bus()
    sio = socketio.AsyncServer(async_mode="aiohttp", logger=False)
    app = web.Application()
    sio.attach(app)
    relay = VideoRelay(sio, robots, **relay_args)
    unsubscribes = [
        bus.subscribe(POSES, relay.add_pose),
        bus.subscribe(FRAME_POSES, relay.add_frame_pose),
    ]
    namespace = ViewerNamespace(relay)
    sio.register_namespace(namespace)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    hub = Hub(bus, relay, server, sio, namespace)
    try:
        yield hub
    finally:
        for viewer in hub.viewers:
            viewer._never.set()
            if viewer.client.connected:
                await viewer.client.disconnect()
        for unsubscribe in unsubscribes:
            unsubscribe()
        await relay.stop()
        await server.close()


@contextlib.asynccontextmanager
async def cameras(
    count: int, fps: float = 30.0, **sim_args: Any
) -> AsyncIterator[list[IpWebcamSim]]:
    """`count` simulated robot cameras, each serving its own distinct JPEGs."""
    sims = [IpWebcamSim(jpegs(8, seed=i), fps=fps, **sim_args) for i in range(count)]
    async with contextlib.AsyncExitStack() as stack:
        for sim in sims:
            await stack.enter_async_context(sim)
        yield sims


def video_url(sim: IpWebcamSim) -> str:
    """The MJPEG URL of a simulated camera."""
    return f"{sim.url}/video"


def write_calibration(path: Path, width: int, height: int) -> Path:
    """A calibration file of a width x height camera (OpenCV YAML)."""
    from arena.vision.camera_model import CameraModel

    matrix = np.array(
        [[0.9 * width, 0, width / 2 - 3], [0, 0.9 * width, height / 2 + 2], [0, 0, 1]]
    )
    CameraModel(matrix, np.array([0.1, -0.05, 0.001, 0.002, 0.01]), width, height).save(path)
    return path
