"""Browser control and app wiring: Socket.IO `/control`, watchdog stops, bus and UDP poses."""

from __future__ import annotations

import asyncio
import json
import socket
from dataclasses import dataclass

import pytest
import socketio
from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.access.auth import OperatorAuth, setup_operator_sessions
from arena.access.seats import Seats
from arena.app.bus import bus_context
from arena.app.keys import BUS, CONFIG, CONTROL, OPERATOR, ROBOTS, SEATS, SIO, STATE
from arena.app.namespaces import namespaces_service
from arena.app.robots import robots_context
from arena.bus import LINK_STATE, ODOMETRY, POSES, Bus
from arena.http.operator import setup_operator
from arena.hub.control import ControlNamespace
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena.robots.gateway import RobotGateway
from arena_robot_clients.sim import SimRobot
from tests.operator_kit import PASSWORD, operator_cookie
from tests.polling import eventually
from tests.robots_kit import join, make_config


@pytest.fixture
def udp_receiver():
    """A loopback UDP socket standing in for the drawing robot's pose receiver."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    yield sock
    sock.close()


async def robot_app(config) -> tuple[web.Application, TestServer]:
    """The robot part of the app (gateway, UDP poses, `/control`) served on loopback."""
    app = web.Application()
    app[CONFIG] = config
    app[SEATS] = Seats()
    app[OPERATOR] = setup_operator_sessions(app, PASSWORD)
    setup_operator(app, app[OPERATOR])
    sio = socketio.AsyncServer(async_mode="aiohttp", logger=False)
    sio.attach(app)
    app[SIO] = sio
    app[BUS] = Bus()
    app.cleanup_ctx.extend(
        [bus_context, robots_context, namespaces_service(STATE, CONTROL).context]
    )
    test_server = TestServer(app, host="127.0.0.1")
    await test_server.start_server()
    return app, test_server


@dataclass(frozen=True)
class ServedRobot:
    """The robot part of the app (`app`) served on loopback (`server`), `robot` joined to it."""

    app: web.Application
    server: TestServer
    robot: SimRobot


@pytest.fixture
async def served(udp_receiver):
    """The robot part of the app on a real aiohttp + Socket.IO server, one sim robot joined."""
    udp_port = udp_receiver.getsockname()[1]
    config = make_config(["p1", "p2"], pool_size=2, udp={"p1": f"127.0.0.1:{udp_port}"})
    app, test_server = await robot_app(config)
    robot = SimRobot("p1", "127.0.0.1", config.gateway.main_port, keep_commands=True)
    robot.start()
    await eventually(lambda: robot.connected.is_set(), timeout_s=20)
    yield ServedRobot(app, test_server, robot)
    await robot.close()
    await test_server.close()


async def browser(
    test_server, cookie: str | None = None, operator: bool = True
) -> socketio.AsyncClient:
    """A Socket.IO client on `/control`: the operator (who may drive any robot), or with
    `operator=False` a browser with `cookie` (none: a stranger)."""
    if operator and cookie is None:
        cookie = await operator_cookie(str(test_server.make_url("")))
    client = socketio.AsyncClient()
    headers = {"Cookie": cookie} if cookie else {}
    await client.connect(
        f"http://127.0.0.1:{test_server.port}", namespaces=["/control"], headers=headers
    )
    return client


async def test_drive_events_reach_the_robot_and_silence_stops_it(served):
    client = await browser(served.server)
    try:
        for _ in range(5):
            ack = await client.call(
                "drive", {"robot": "p1", "left": 2.0, "right": 1.0}, namespace="/control"
            )
            assert ack == {"ok": True}
            await asyncio.sleep(0.05)
        await eventually(lambda: served.robot.last_command is not None)
        assert (served.robot.last_command.left, served.robot.last_command.right) == (2.0, 1.0)
        assert served.robot.last_command.ttl_s == 0.3
        last_drive_at = served.robot.last_command.received_at
        stops = served.robot.stops
        await eventually(lambda: served.robot.stops > stops, timeout_s=20)
        loop_now = asyncio.get_running_loop().time()
        assert loop_now - last_drive_at < 0.45  # stop within 300 ms of silence (+ scheduling)
        assert served.app[CONTROL].silence_stops == 1
    finally:
        await client.disconnect()


async def test_leaving_browser_stops_its_robot(served):
    client = await browser(served.server)
    await client.call("drive", {"robot": "p1", "left": 1.0, "right": 1.0}, namespace="/control")
    await eventually(lambda: served.robot.last_command is not None)
    stops = served.robot.stops
    left_at = asyncio.get_running_loop().time()
    await client.disconnect()
    await eventually(lambda: served.robot.stops > stops, timeout_s=20)
    assert asyncio.get_running_loop().time() - left_at < 0.3
    assert served.app[CONTROL].silence_stops == 0  # it was the disconnect, not the watchdog


async def test_bad_drive_events_are_answered_not_obeyed(served):
    client = await browser(served.server)
    try:
        cases = [
            ("nope", "drive needs"),
            ({"robot": "ghost", "left": 1, "right": 1}, "unknown robot 'ghost'"),
            ({"robot": "p1", "left": "fast", "right": 1}, "left must be a number"),
            ({"robot": "p1", "left": 1, "right": True}, "right must be a number"),
            ({"robot": "p2", "left": 1, "right": 1}, "robot 'p2' is offline"),
        ]
        for data, reason in cases:
            ack = await client.call("drive", data, namespace="/control")
            assert ack["ok"] is False and reason in ack["error"], data
        assert served.robot.last_command is None
        stops = served.robot.stops
        stranger = await browser(served.server, operator=False)
        ack = await stranger.call(
            "drive", {"robot": "p1", "left": 1, "right": 1}, namespace="/control"
        )
        assert ack["ok"] is False and "no robot is bound to this browser" in ack["error"]
        ack = await stranger.call("emergency_stop", namespace="/control")
        assert ack["ok"] is False and "only the operator and seated players" in ack["error"]
        assert served.robot.stops == stops
        ack = await client.call("emergency_stop", namespace="/control")
        assert ack == {"ok": True, "stopped": 1}
        await eventually(lambda: served.robot.stops > stops)
        ack = await client.call(
            "drive", {"robot": "p1", "left": 1, "right": 1}, namespace="/control"
        )
        assert ack == {"ok": False, "error": "emergency stop in force"}
        # Only the operator may lift the stop.
        assert await stranger.call("resume", namespace="/control") == {
            "ok": False,
            "error": "only the operator may resume (sign in at /operator)",
        }
        await stranger.disconnect()
        assert await client.call("resume", namespace="/control") == {"ok": True}
        assert served.robot.last_command is None  # lifting the stop does not move anything
        ack = await client.call(
            "drive", {"robot": "p1", "left": 1, "right": 1}, namespace="/control"
        )
        assert ack["ok"] is True, ack
        await eventually(lambda: served.robot.last_command is not None)
    finally:
        await client.disconnect()


async def test_odometry_link_state_and_udp_poses_flow_through_the_bus(served, udp_receiver):
    bus = served.app[BUS]
    await eventually(lambda: "p1" in bus.latest(ODOMETRY))
    assert bus.latest(LINK_STATE)["p1"].connected
    loop = asyncio.get_running_loop()
    for i in range(3):
        bus.publish(
            POSES, RobotPose("p1", 20, Pose2D(0.1 * i, 0.2, 0.3), 10.0 + i, PoseSource.FUSED)
        )
    bus.publish(POSES, RobotPose("p1", 20, Pose2D(9, 9, 0), 10.0, PoseSource.FUSED))  # old
    bus.publish(POSES, RobotPose("p2", 21, Pose2D(1, 1, 0), 11.0, PoseSource.FUSED))  # no udp
    datagrams = []
    async with asyncio.timeout(2.0):
        while len(datagrams) < 3:
            datagrams.append(json.loads(await loop.sock_recv(udp_receiver, 2048)))
    assert [d["seq"] for d in datagrams] == [1, 2, 3]
    assert datagrams[2] == {"robot": "p1", "t": 12.0, "x": 0.2, "y": 0.2, "yaw": 0.3, "seq": 3}
    assert served.app[ROBOTS].udp.sent == 3
    await served.robot.close()
    await eventually(lambda: not bus.latest(LINK_STATE)["p1"].connected)


async def test_closed_namespace_refuses_politely():
    gateway = RobotGateway(make_config(["p1"]), lambda sample: None, lambda state: None)
    namespace = ControlNamespace(gateway, Seats(), OperatorAuth(None))
    namespace.close()
    for event, data in (
        ("drive", {"robot": "p1", "left": 0, "right": 0}),
        ("emergency_stop", None),
    ):
        ack = await namespace.trigger_event(event, "sid", data)
        assert ack == {"ok": False, "error": "robot gateway is not running"}, event


async def test_app_shutdown_stops_every_robot_before_closing_its_socket():
    config = make_config(["p1", "p2"], pool_size=2)
    app, test_server = await robot_app(config)
    links = [await join(config, "p1"), await join(config, "p2")]
    await eventually(lambda: all(s.connected for s in app[ROBOTS].gateway.links.values()))
    assert app[ROBOTS].gateway.drive("p1", 1.0, 1.0, ttl_s=2.0)
    await test_server.close()  # the app's cleanup: robots first get stop, then EOF
    for link in links:
        kinds = []
        async with asyncio.timeout(2.0):
            while (message := await link.recv()) is not None:
                kinds.append(message["type"])
        assert "stop" in kinds, kinds
        assert "drive" not in kinds[kinds.index("stop") :], kinds
    assert app[ROBOTS].gateway.pool.free == 2
