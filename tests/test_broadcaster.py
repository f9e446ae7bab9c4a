"""The state broadcaster over real Socket.IO: a snapshot on connect, then coalesced diffs."""

from __future__ import annotations

import asyncio

import socketio
from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.bus import POSES, Bus
from arena.hub.broadcaster import NAMESPACE, Broadcaster
from arena.model.jsonable import to_jsonable
from arena.model.types import Pose2D, PoseSource, RobotPose


def pose(robot: str, x: float) -> RobotPose:
    """A camera pose of `robot` at (x, 0)."""
    return RobotPose(robot, 4, Pose2D(x, 0.0, 0.5), t=1.0, source=PoseSource.CAMERA)


def test_to_jsonable_flattens_value_objects() -> None:
    data = to_jsonable(pose("a", float("nan")))
    assert data == {"robot": "a", "marker_id": 4, "pose": {"x": None, "y": 0.0, "yaw": 0.5},
                    "t": 1.0, "source": "camera", "stale": False}  # fmt: skip


async def test_snapshot_then_diffs() -> None:
    bus = Bus()
    sio = socketio.AsyncServer(async_mode="aiohttp")
    app = web.Application()
    sio.attach(app)
    broadcaster = Broadcaster(bus, sio, rate_hz=50)
    broadcaster.add_topic(POSES)
    bus.publish(POSES, pose("a", 1.0))
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    await broadcaster.start()
    client = socketio.AsyncClient()
    snapshots: asyncio.Queue = asyncio.Queue()
    diffs: asyncio.Queue = asyncio.Queue()
    client.on("snapshot", snapshots.put_nowait, namespace=NAMESPACE)
    client.on("diff", diffs.put_nowait, namespace=NAMESPACE)
    try:
        await client.connect(str(server.make_url("/")), namespaces=[NAMESPACE],
                             transports=["websocket"])  # fmt: skip
        snapshot = await asyncio.wait_for(snapshots.get(), 5)
        assert [p["pose"]["x"] for p in snapshot["poses"]] == [1.0]
        # Three updates of one robot inside one period arrive as its latest value only.
        for x in (2.0, 3.0, 4.0):
            bus.publish(POSES, pose("b", x))
        diff = await asyncio.wait_for(diffs.get(), 5)
        while all(p["robot"] != "b" for p in diff["poses"]):  # skip the pre-connect diff of "a"
            diff = await asyncio.wait_for(diffs.get(), 5)
        assert [(p["robot"], p["pose"]["x"]) for p in diff["poses"]] == [("b", 4.0)]
    finally:
        await client.disconnect()
        await broadcaster.stop()
        await server.close()
