"""The state broadcaster over real Socket.IO: a snapshot on connect, then coalesced diffs."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

import pytest
import socketio
from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.bus import POSES, Bus
from arena.hub.broadcaster import NAMESPACE, Broadcaster
from arena.hub.emitter import Emitter
from arena.model.jsonable import to_jsonable
from arena.model.types import Pose2D, PoseSource, RobotPose
from tests.polling import eventually
from tests.raw_ws import frame, raw_socketio, read_frame


def pose(robot: str, x: float) -> RobotPose:
    """A camera pose of `robot` at (x, 0)."""
    return RobotPose(robot, 4, Pose2D(x, 0.0, 0.5), t=1.0, source=PoseSource.CAMERA)


async def start_hub(
    rate_hz: float, first: RobotPose | None = None, clock: Callable[[], float] = time.monotonic
) -> tuple[Bus, Broadcaster, Emitter, TestServer]:
    """A bus, a Socket.IO server on loopback and a started emitter with a broadcaster of POSES.

    `first` is published before the broadcaster starts, so it is in every snapshot; `clock` is
    the broadcaster's (its send budget's).
    """
    bus = Bus()
    sio = socketio.AsyncServer(async_mode="aiohttp")
    app = web.Application()
    sio.attach(app)
    emitter = Emitter(sio)
    broadcaster = Broadcaster(bus, emitter, rate_hz=rate_hz, clock=clock)
    sio.on("connect", broadcaster.on_connect, namespace="/state")
    broadcaster.add_topic(POSES)
    emitter.add(broadcaster)
    if first is not None:
        bus.publish(POSES, first)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    await emitter.start()
    return bus, broadcaster, emitter, server


def test_to_jsonable_flattens_value_objects() -> None:
    data = to_jsonable(pose("a", float("nan")))
    assert data == {"robot": "a", "marker_id": 4, "pose": {"x": None, "y": 0.0, "yaw": 0.5},
                    "t": 1.0, "source": "camera", "stale": False, "seen_t": None}  # fmt: skip


def test_to_jsonable_writes_score_rows_as_json() -> None:
    import uuid
    from datetime import UTC, datetime

    from arena.store import HighScore

    game = uuid.UUID(int=7)
    when = datetime(2026, 12, 14, 5, 0, tzinfo=UTC)
    row = HighScore(id=3, game_id=game, nickname="Ada", score=900, players=1, created_at=when)
    assert to_jsonable(row) == {"id": 3, "game_id": str(game), "nickname": "Ada", "score": 900,
                                "players": 1, "created_at": "2026-12-14T05:00:00+00:00",
                                "arena": ""}  # fmt: skip


async def test_snapshot_then_diffs() -> None:
    bus, _, emitter, server = await start_hub(rate_hz=50, first=pose("a", 1.0))
    client = socketio.AsyncClient()
    snapshots: asyncio.Queue = asyncio.Queue()
    diffs: asyncio.Queue = asyncio.Queue()
    client.on("snapshot", snapshots.put_nowait, namespace=NAMESPACE)
    client.on("diff", diffs.put_nowait, namespace=NAMESPACE)
    try:
        await client.connect(str(server.make_url("/")), namespaces=[NAMESPACE],
                             transports=["websocket"])  # fmt: skip
        snapshot = await asyncio.wait_for(snapshots.get(), 30)
        assert [p["pose"]["x"] for p in snapshot["poses"]] == [1.0]
        # Three updates of one robot inside one period arrive as its latest value only.
        for x in (2.0, 3.0, 4.0):
            bus.publish(POSES, pose("b", x))
        diff = await asyncio.wait_for(diffs.get(), 30)
        while all(p["robot"] != "b" for p in diff["poses"]):  # skip the pre-connect diff of "a"
            diff = await asyncio.wait_for(diffs.get(), 30)
        assert [(p["robot"], p["pose"]["x"]) for p in diff["poses"]] == [("b", 4.0)]
    finally:
        await client.disconnect()
        await emitter.stop()
        await server.close()


@pytest.mark.slow
@pytest.mark.timeout(240)  # a loaded machine publishes and encodes the flood slowly
async def test_a_client_that_stops_reading_is_dropped_while_a_reader_keeps_up() -> None:
    bus, broadcaster, emitter, server = await start_hub(rate_hz=20)
    reader = socketio.AsyncClient()
    diffs: list[dict] = []
    reader.on("diff", diffs.append, namespace=NAMESPACE)
    try:
        await reader.connect(str(server.make_url("/")), namespaces=[NAMESPACE],
                             transports=["websocket"])  # fmt: skip
        # A raw engine.io websocket that joins /state and then never reads again. Its small
        # receive buffer keeps loopback autotuning (tcp_rmem allows up to 32 MB) from soaking
        # up many seconds of diffs before the server-side queue even starts to grow.
        stalled, writer = await raw_socketio(server.port, rcvbuf=4096)
        writer.write(frame(f"40{NAMESPACE},"))
        while not (await asyncio.wait_for(read_frame(stalled), 30)).startswith(f"40{NAMESPACE},"):
            pass  # the snapshot may come first
        loop = asyncio.get_running_loop()
        deadline = loop.time() + 180  # a ceiling for a starved machine; it takes seconds
        step = 0
        # Large diffs fill the socket buffers quickly, then the server-side queue grows.
        while broadcaster.dropped_clients == 0 and loop.time() < deadline:
            step += 1
            for i in range(1000):
                bus.publish(POSES, pose(f"robot-{i}", step + i / 1e4))
            await asyncio.sleep(0.05)
        assert broadcaster.dropped_clients == 1
        writer.close()
        assert reader.connected  # the client that reads is never dropped
        assert len(diffs) > 10
    finally:
        await reader.disconnect()
        await emitter.stop()
        await server.close()


async def test_a_fresh_pose_goes_out_at_once_even_right_after_a_send() -> None:
    # At 2 diffs a second a fixed pace would hold the second pose back for 0.5 s. The
    # broadcaster's clock stands still here: a pose held back for any time would never go out.
    bus, _, emitter, server = await start_hub(rate_hz=2, clock=lambda: 100.0)
    client = socketio.AsyncClient()
    arrived: asyncio.Queue = asyncio.Queue()
    client.on("diff", arrived.put_nowait, namespace=NAMESPACE)
    try:
        await client.connect(str(server.make_url("/")), namespaces=[NAMESPACE],
                             transports=["websocket"])  # fmt: skip
        for x in (1.0, 2.0):
            bus.publish(POSES, pose("a", x))
            diff = await asyncio.wait_for(arrived.get(), 30)
            assert diff["poses"][0]["pose"]["x"] == x
    finally:
        await client.disconnect()
        await emitter.stop()
        await server.close()


async def test_a_flood_is_coalesced_to_the_sustained_rate() -> None:
    bus, _, emitter, server = await start_hub(rate_hz=10)
    client = socketio.AsyncClient()
    diffs: list[dict] = []
    client.on("diff", diffs.append, namespace=NAMESPACE)
    try:
        await client.connect(str(server.make_url("/")), namespaces=[NAMESPACE],
                             transports=["websocket"])  # fmt: skip
        started = time.monotonic()
        for i in range(200):  # 200 updates over about a second, each given the loop
            bus.publish(POSES, pose("a", float(i)))
            await asyncio.sleep(0.005)
        # Nothing newest is lost: the last coalesced diff brings the last update.
        await eventually(lambda: diffs and diffs[-1]["poses"][-1]["pose"]["x"] == 199.0)
        # rate * time + burst (+ the tail, sent once the budget allows it)
        assert 5 <= len(diffs) <= 10 * (time.monotonic() - started) + 4 + 1
    finally:
        await client.disconnect()
        await emitter.stop()
        await server.close()
