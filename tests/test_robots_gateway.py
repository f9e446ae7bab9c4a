"""Gateway behaviour over real loopback sockets: handshake, drive, odometry, link state, rejoin."""

from __future__ import annotations

import asyncio
import itertools
import socket
from pathlib import Path

import pytest

from arena.robots.gateway import RobotGateway
from tests.polling import eventually
from tests.robots_kit import LineClient, join, make_config, running_gateway


@pytest.fixture
async def arena():
    """A running gateway for robots r1..r3 (r2 has a token) and what it published."""
    config = make_config(["r1", "r2", "r3"], pool_size=3, tokens={"r2": "s3cret"})
    async with running_gateway(config) as running:
        yield running


async def test_handshake_assigns_a_pool_port_and_welcomes(arena):
    main = await LineClient.connect(arena.config.gateway.main_port)
    await main.send({"type": "hello", "robot": "r1", "protocol": 1})
    assign = await main.recv()
    assert assign["type"] == "assign"
    assert arena.config.gateway.pool_first <= assign["port"] <= arena.config.gateway.pool_last
    assert await main.closed()
    link = await LineClient.connect(assign["port"])
    await link.send({"type": "hello", "robot": "r1", "session": assign["session"]})
    assert await link.recv() == {"type": "welcome", "heartbeat_s": 0.1}
    await eventually(lambda: arena.gateway.links["r1"].connected)
    assert arena.gateway.links["r1"].port == assign["port"]
    assert arena.gateway.pool.free == 2
    assert arena.states[-1].robot == "r1" and arena.states[-1].connected
    link.close()
    await eventually(lambda: not arena.gateway.links["r1"].connected)
    assert arena.gateway.pool.free == 3


async def test_token_is_checked(arena):
    main = await LineClient.connect(arena.config.gateway.main_port)
    await main.send({"type": "hello", "robot": "r2", "protocol": 1, "token": "wrong"})
    assert await main.recv() == {"type": "error", "reason": "bad token for robot 'r2'"}
    assert arena.gateway.faults["bad_token"] == 1
    link = await join(arena.config, "r2", token="s3cret")
    await eventually(lambda: arena.gateway.links["r2"].connected)
    link.close()


async def test_drive_is_clamped_sequenced_and_stop_all_reaches_everyone(arena):
    one, three = await join(arena.config, "r1"), await join(arena.config, "r3")
    await eventually(lambda: arena.gateway.links["r3"].connected)
    assert arena.gateway.drive("r1", 50.0, -3.0, ttl_s=0.3)
    assert arena.gateway.drive("r1", 1.0, 2.0)
    first = await one.recv_type("drive")
    second = await one.recv_type("drive")
    assert (first["left"], first["right"], first["ttl_s"]) == (20.0, -3.0, 0.3)
    assert second["seq"] == first["seq"] + 1
    with pytest.raises(ValueError):
        arena.gateway.drive("r1", float("nan"), 0.0)
    with pytest.raises(KeyError):
        arena.gateway.drive("nobody", 0.0, 0.0)
    assert not arena.gateway.drive("r2", 1.0, 1.0)  # not connected
    assert arena.gateway.stop_all() == 2
    assert (await one.recv_type("stop"))["type"] == "stop"
    assert (await three.recv_type("stop"))["type"] == "stop"
    assert arena.gateway.drive("r1", 1.0, 1.0) is None  # the emergency stop latches
    arena.gateway.resume()
    assert arena.gateway.drive("r1", 1.0, 1.0) == second["seq"] + 1


async def test_odometry_is_published_on_the_server_clock_and_rtt_measured(arena):
    link = await join(arena.config, "r1")
    ping = await link.recv_type("ping")
    await link.send({"type": "pong", "id": ping["id"]})
    for i in range(5):
        await link.send(
            {"type": "odometry", "t": 100.0 + i * 0.05, "omega_left": 1.5, "omega_right": -0.5}
        )
    await link.send({"type": "status", "battery": 7.9})
    await eventually(lambda: len(arena.odometry) == 5 and arena.gateway.links["r1"].battery == 7.9)
    assert [s.robot for s in arena.odometry] == ["r1"] * 5
    assert arena.odometry[0].omega_left == 1.5 and arena.odometry[0].omega_right == -0.5
    loop_now = asyncio.get_running_loop().time()
    assert all(abs(s.t - loop_now) < 1.0 for s in arena.odometry)  # mapped off the robot's clock
    steps = [b.t - a.t for a, b in itertools.pairwise(arena.odometry)]
    assert all(0.0 <= d <= 0.06 for d in steps)
    state = arena.gateway.links["r1"]
    assert state.rtt_ms is not None and 0.0 <= state.rtt_ms < 500.0
    assert state.messages == 7 and state.errors == 0
    assert any(s.battery == 7.9 for s in arena.states)


async def test_live_robot_is_refused_a_dead_link_is_replaced(arena):
    first = await join(arena.config, "r1")
    await eventually(lambda: arena.gateway.links["r1"].connected)
    await first.send({"type": "pong"})
    main = await LineClient.connect(arena.config.gateway.main_port)
    await main.send({"type": "hello", "robot": "r1", "protocol": 1})
    assert await main.recv() == {"type": "error", "reason": "robot 'r1' is still connected"}
    # The first link goes silent (half-open WiFi): the watchdog declares it dead.
    await eventually(lambda: not arena.gateway.links["r1"].connected, timeout_s=20)
    second = await join(arena.config, "r1")
    await eventually(lambda: arena.gateway.links["r1"].connected)
    assert arena.gateway.links["r1"].connects == 2
    assert arena.gateway.pool.free == 2
    second.close()
    first.close()


async def test_rejoining_robot_gets_its_pen_and_running_command_back(arena):
    link = await join(arena.config, "r1")
    arena.gateway.pen("r1", True)
    arena.gateway.drive("r1", 2.0, 2.0, ttl_s=2.0)
    await link.recv_type("drive")
    link.writer.transport.abort()
    await eventually(lambda: not arena.gateway.links["r1"].connected)
    again = await join(arena.config, "r1")
    assert (await again.recv_type("pen"))["down"] is True
    resent = await again.recv_type("drive")
    assert resent["left"] == 2.0 and 0.0 < resent["ttl_s"] < 2.0
    again.close()


async def test_shutdown_sends_stop_before_closing():
    config = make_config(["r1", "r2"], pool_size=2)
    gateway = RobotGateway(config, lambda s: None, lambda s: None)
    await gateway.start()
    links = [await join(config, "r1"), await join(config, "r2")]
    await eventually(lambda: all(s.connected for s in gateway.links.values()))
    await gateway.stop()
    for link in links:
        assert (await link.recv_type("stop"))["type"] == "stop"
        assert await link.closed()
    assert gateway.pool.free == 2


async def test_service_without_robots_opens_no_ports_and_a_taken_port_is_named():
    from arena.config import parse_config
    from arena.robots.fleet import RobotFleet

    empty = RobotFleet(parse_config({}, Path("empty.toml")), lambda s: None, lambda s: None)
    await empty.start()
    assert not empty.gateway.running
    await empty.stop()
    config = make_config(["r1"], pool_size=1)
    blocker = socket.socket()
    blocker.bind(("127.0.0.1", config.gateway.main_port))
    blocker.listen()
    try:
        service = RobotFleet(config, lambda s: None, lambda s: None)
        with pytest.raises(OSError, match=f"robot gateway main port {config.gateway.main_port}"):
            await service.start()
    finally:
        blocker.close()


async def test_a_session_is_bound_to_its_robot_and_its_port(arena):
    main = await LineClient.connect(arena.config.gateway.main_port)
    await main.send({"type": "hello", "robot": "r1", "protocol": 1})
    assign = await main.recv()
    others = [p for p in range(arena.config.gateway.pool_first, arena.config.gateway.pool_last + 1)]
    other_port = next(p for p in others if p != assign["port"])
    # Another robot presenting r1's session, and r1 itself on a port it was not given.
    for port, robot in ((assign["port"], "r3"), (other_port, "r1")):
        thief = await LineClient.connect(port)
        await thief.send({"type": "hello", "robot": robot, "session": assign["session"]})
        assert "no session" in (await thief.recv())["reason"]
        assert await thief.closed()
    assert arena.gateway.faults["no_session"] == 2
    assert not arena.gateway.links["r3"].connected
    # The session survived the attempts: r1 still claims it on its own port.
    link = await LineClient.connect(assign["port"])
    await link.send({"type": "hello", "robot": "r1", "session": assign["session"]})
    assert (await link.recv())["type"] == "welcome"
    await eventually(lambda: arena.gateway.links["r1"].connected)
    link.close()


async def test_a_missing_token_and_garbage_first_lines_are_refused(arena):
    main = await LineClient.connect(arena.config.gateway.main_port)
    await main.send({"type": "hello", "robot": "r2", "protocol": 1})  # r2 needs a token
    assert await main.recv() == {"type": "error", "reason": "bad token for robot 'r2'"}
    for port, line, reason in (
        (arena.config.gateway.main_port, b"\xff\xfe\x80\n", "line is not UTF-8"),
        (arena.config.gateway.main_port, b"GET / HTTP/1.1\r\n\r\n", "line is not valid JSON"),
        (arena.config.gateway.pool_first, b"\xc3\x28 garbage\n", "line is not UTF-8"),
        (arena.config.gateway.pool_first, b'{"type": "hello"}\n', "needs 'robot'"),
    ):
        client = await LineClient.connect(port)
        await client.send(line)
        assert reason in (await client.recv())["reason"], line
        assert await client.closed()
    assert arena.gateway.faults["bad_token"] == 1 and arena.gateway.faults["bad_line"] == 4
    assert (
        arena.gateway.pool.free == arena.gateway.pool.size and arena.gateway.pending_handshakes == 0
    )


async def test_a_dead_link_not_yet_noticed_is_replaced_by_the_new_connection():
    """The watchdog has not fired yet, but the robot is silent past the timeout: it may rejoin."""
    now = [1000.0]
    config = make_config(["r1"], pool_size=2, gateway={"heartbeat_s": 5.0, "link_timeout_s": 5.5})
    gateway = RobotGateway(config, lambda s: None, lambda s: None, clock=lambda: now[0])
    await gateway.start()
    try:
        old = await join(config, "r1")
        await eventually(lambda: gateway.links["r1"].connected)
        now[0] += 1.0  # still within link_timeout_s: refused
        main = await LineClient.connect(config.gateway.main_port)
        await main.send({"type": "hello", "robot": "r1", "protocol": 1})
        assert (await main.recv())["reason"] == "robot 'r1' is still connected"
        now[0] += 5.0  # silent past the timeout, but the next heartbeat is seconds away
        new = await join(config, "r1")
        assert await old.closed(timeout_s=20)  # the old socket is closed by the server
        await eventually(lambda: gateway.links["r1"].connected)
        assert gateway.links["r1"].connects == 2
        assert gateway.pool.free == 1  # the old port went back (and may be the new one)
        new.close()
        await eventually(lambda: gateway.pool.free == 2)
    finally:
        await gateway.stop()
