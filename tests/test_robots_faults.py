"""Faults and bad input against the real gateway: each one answered, counted, nothing stuck."""

from __future__ import annotations

import asyncio
import logging
import random

import pytest

from arena.robots.gateway import MAX_HANDSHAKES_PER_ADDRESS
from arena_robot_clients.sim import SimRobot
from arena_robot_clients.sim.fleet import make_fleet
from tests.polling import eventually
from tests.robots_kit import LineClient, join, make_config, running_gateway

NAMES = [f"bot{i}" for i in range(10)]


@pytest.fixture
async def arena():
    """A running gateway for ten robots on free loopback ports."""
    async with running_gateway(make_config(NAMES, pool_size=10)) as running:
        yield running


async def assert_serving(config, gateway) -> None:
    """The gateway still hands out ports and every port is back in the pool afterwards."""
    link = await join(config, "bot9")
    await eventually(lambda: gateway.links["bot9"].connected)
    link.close()
    await eventually(lambda: gateway.pool.free == gateway.pool.size)
    assert gateway.pending_handshakes == 0


@pytest.mark.slow
async def test_fault_injector_drops_links_at_random_no_port_leaks(arena):
    robots = make_fleet(NAMES, "127.0.0.1", arena.config.gateway.main_port)
    for robot in robots:
        robot.start()
    await eventually(lambda: all(r.connected.is_set() for r in robots), timeout_s=20)
    arena.gateway.pen("bot3", True)
    rng = random.Random(7)
    dropped = set()
    for tick in range(60):  # 3 s of driving at 20 Hz with a drop every few ticks
        for name in NAMES:
            arena.gateway.drive(name, 1.0, 1.0 + tick * 0.01)
        if tick % 3 == 0:
            victim = rng.choice(robots)
            victim.drop_connection()
            dropped.add(victim.name)
        await asyncio.sleep(0.05)
    bot3 = next(r for r in robots if r.name == "bot3")
    bot3.pen_down = False
    bot3.drop_connection()
    await eventually(lambda: all(r.connected.is_set() for r in robots), timeout_s=20)
    await eventually(lambda: bot3.pen_down, timeout_s=20)  # rejoined with its state
    for robot in robots:
        assert robot.connects >= (2 if robot.name in dropped else 1)
    assert arena.gateway.links["bot3"].connects >= 2
    seen = {s.robot for s in arena.odometry}
    assert seen == set(NAMES)
    for robot in robots:
        await robot.close()
    await eventually(lambda: arena.gateway.pool.free == arena.gateway.pool.size, timeout_s=20)
    assert not any(s.connected for s in arena.gateway.links.values())
    assert len(arena.gateway.sessions) == 0


async def test_garbage_partial_and_non_utf8_lines_on_a_link(arena):
    link = await join(arena.config, "bot1")
    await link.send(b"this is not json\n")
    assert (await link.recv_type("error"))["reason"] == "line is not valid JSON"
    await link.send(b"\xff\xfe\x00garbage\n")
    assert (await link.recv_type("error"))["reason"] == "line is not UTF-8"
    await link.send(b'{"type": "warp"}\n')
    assert "unknown message type" in (await link.recv_type("error"))["reason"]
    line = b'{"type": "odometry", "t": 1.0, "omega_left": 2.0, "omega_right": 3.0}\n'
    for i in range(0, len(line), 7):  # partial lines arrive in dribs
        await link.send(line[i : i + 7])
        await asyncio.sleep(0.005)
    await eventually(lambda: len(arena.odometry) == 1)
    assert (arena.odometry[0].omega_left, arena.odometry[0].omega_right) == (2.0, 3.0)
    state = arena.gateway.links["bot1"]
    assert state.connected and state.errors == 3
    assert arena.gateway.faults["bad_line"] == 3
    link.close()
    await assert_serving(arena.config, arena.gateway)


async def test_ten_megabyte_line_is_refused_without_buffering(arena):
    link = await join(arena.config, "bot1")
    chunk = b"A" * (1024 * 1024)
    for _ in range(10):
        await link.send(chunk)
    await link.send(b"\n" + b'{"type":"odometry","t":1,"omega_left":0,"omega_right":0}\n')
    assert (await link.recv_type("error", timeout_s=20))["reason"] == (
        "line longer than 65536 bytes"
    )
    await eventually(lambda: len(arena.odometry) == 1, timeout_s=20)
    assert arena.gateway.links["bot1"].connected
    assert arena.gateway.faults["overlong"] == 1
    # On the main port the same line ends the handshake.
    main = await LineClient.connect(arena.config.gateway.main_port)
    main.writer.write(chunk)
    assert (await main.recv())["reason"] == "line longer than 65536 bytes"
    assert await main.closed()
    link.close()
    await assert_serving(arena.config, arena.gateway)


async def test_a_peer_that_keeps_sending_garbage_is_dropped(arena, caplog):
    caplog.set_level(logging.WARNING, logger="arena.robots")
    link = await join(arena.config, "bot2")
    await link.send(b"garbage\n" * 50)
    assert await link.closed()
    assert arena.gateway.faults["dropped"] == 1
    assert arena.gateway.links["bot2"].errors == 10
    bad_line_logs = [r for r in caplog.records if "bad_line" in r.getMessage()]
    assert len(bad_line_logs) == 1  # logged once per peer, counted every time
    await assert_serving(arena.config, arena.gateway)


async def test_slowloris_on_main_and_pool_ports_is_cut_at_the_timeout(arena):
    silent_main = await LineClient.connect(arena.config.gateway.main_port)
    dripping_main = await LineClient.connect(arena.config.gateway.main_port)
    silent_pool = await LineClient.connect(arena.config.gateway.pool_first)
    loop = asyncio.get_running_loop()
    started = loop.time()
    with pytest.raises(ConnectionError):
        for _ in range(30):  # one byte every 0.05 s never completes a line
            await dripping_main.send(b"{")
            await asyncio.sleep(0.05)
    assert loop.time() - started < 1.0  # cut at the 0.5 s deadline although it kept sending
    for client in (silent_main, silent_pool):
        assert await client.closed(timeout_s=20)
    assert arena.gateway.faults["handshake_timeout"] == 3
    # A welcomed robot that goes silent is cut by the link watchdog.
    link = await join(arena.config, "bot4")
    assert await link.closed(timeout_s=20)
    assert arena.gateway.faults["silent"] == 1
    await assert_serving(arena.config, arena.gateway)


async def test_pool_port_without_session_unknown_robot_and_stale_session(arena):
    stray = await LineClient.connect(arena.config.gateway.pool_first + 3)
    await stray.send({"type": "hello", "robot": "bot1", "session": "made-up"})
    assert "no session" in (await stray.recv())["reason"]
    assert await stray.closed()
    main = await LineClient.connect(arena.config.gateway.main_port)
    await main.send({"type": "hello", "robot": "intruder", "protocol": 1})
    assert await main.recv() == {"type": "error", "reason": "unknown robot 'intruder'"}
    main = await LineClient.connect(arena.config.gateway.main_port)
    await main.send({"type": "odometry", "t": 0, "omega_left": 0, "omega_right": 0})
    assert (await main.recv())["reason"] == "the first message must be hello"
    # An assigned port that is never claimed goes back to the pool when its session expires.
    main = await LineClient.connect(arena.config.gateway.main_port)
    await main.send({"type": "hello", "robot": "bot5", "protocol": 1})
    assign = await main.recv()
    assert arena.gateway.pool.free == arena.gateway.pool.size - 1
    await eventually(lambda: arena.gateway.pool.free == arena.gateway.pool.size, timeout_s=20)
    late = await LineClient.connect(assign["port"])
    await late.send({"type": "hello", "robot": "bot5", "session": assign["session"]})
    assert "no session" in (await late.recv())["reason"]
    assert arena.gateway.faults["unknown_robot"] == 1 and arena.gateway.faults["no_session"] == 2
    await assert_serving(arena.config, arena.gateway)


async def test_two_hundred_connection_attempts_in_a_second(arena):
    port = arena.config.gateway.main_port

    async def attempt(i: int) -> str:
        try:
            client = await LineClient.connect(port)
        except OSError:
            return "refused"
        try:
            if i % 2:
                await client.send({"type": "hello", "robot": f"ghost{i}", "protocol": 1})
            answer = await client.recv(timeout_s=20)
            return answer["type"] if answer else "closed"
        except (ConnectionError, TimeoutError):
            return "closed"
        finally:
            client.close()

    loop = asyncio.get_running_loop()
    started = loop.time()
    tasks = []
    for i in range(200):
        tasks.append(asyncio.create_task(attempt(i)))
        await asyncio.sleep(0.004)
    robot = SimRobot("bot0", "127.0.0.1", port)
    robot.start()
    outcomes = await asyncio.gather(*tasks)
    assert loop.time() - started < 5.0
    assert set(outcomes) <= {"error", "closed", "refused"}
    # One address holds at most MAX_HANDSHAKES_PER_ADDRESS slots; the ghosts in them got
    # their answer, the rest were cut at once.
    assert outcomes.count("error") >= MAX_HANDSHAKES_PER_ADDRESS
    assert arena.gateway.faults["busy"] + arena.gateway.faults["unknown_robot"] >= 100
    await eventually(lambda: robot.connected.is_set(), timeout_s=20)  # a real robot got in
    await robot.close()
    await assert_serving(arena.config, arena.gateway)
