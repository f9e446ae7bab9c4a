"""Attacks on the real robot gateway from other loopback addresses: floods, impostors, drive storms.

Loopback has a whole /8: the attacker connects from 127.0.0.2, the real robot from 127.0.0.1,
as two hosts on a LAN would.
"""

from __future__ import annotations

import asyncio
import contextlib
import time

import pytest

from arena.robots.gateway import RobotGateway, tokenless_warnings
from arena.robots.handshake import IDLE_CUT_S
from tests.polling import eventually
from tests.robots_kit import LineClient, join, make_config

ATTACKER = "127.0.0.2"


async def connect_from(address: str, port: int) -> LineClient:
    """A raw line client to 127.0.0.1:`port` whose source address is `address`."""
    reader, writer = await asyncio.open_connection("127.0.0.1", port, local_addr=(address, 0))
    return LineClient(reader, writer)


@pytest.fixture
async def gateway_for():
    """Start a gateway for a config; stop it after the test."""
    gateways: list[RobotGateway] = []

    async def start(config) -> RobotGateway:
        """A running gateway for `config`, collecting nothing."""
        gateway = RobotGateway(config, lambda sample: None, lambda state: None)
        await gateway.start()
        gateways.append(gateway)
        return gateway

    yield start
    for gateway in gateways:
        await gateway.stop()


async def test_an_idle_flood_from_one_address_does_not_keep_robots_out(gateway_for) -> None:
    config = make_config(["r1"], pool_size=2, gateway={"handshake_timeout_s": 3.0})
    gateway = await gateway_for(config)
    port = config.gateway.main_port
    stop = asyncio.Event()
    opened = 0

    async def flooder() -> None:
        """Keep one idle connection open, reopening it whenever it is cut."""
        nonlocal opened
        while not stop.is_set():
            try:
                client = await connect_from(ATTACKER, port)
            except OSError:
                await asyncio.sleep(0.01)
                continue
            opened += 1
            await client.closed(timeout_s=10)
            client.close()

    floods = [asyncio.create_task(flooder()) for _ in range(64)]
    try:
        await eventually(lambda: opened >= 64, timeout_s=20)
        joins = 0
        for _ in range(10):
            link = await join(config, "r1")
            await eventually(lambda: gateway.links["r1"].connected)
            link.close()
            await eventually(lambda: not gateway.links["r1"].connected)
            joins += 1
        assert joins == 10
        # The flood never held more than its address's share of handshake slots.
        assert gateway.faults["busy"] > 0
    finally:
        stop.set()
        for task in floods:
            task.cancel()
        await asyncio.gather(*floods, return_exceptions=True)


async def test_an_idle_connection_is_cut_fast_but_a_slow_hello_still_gets_in(gateway_for) -> None:
    config = make_config(["r1"], pool_size=2, gateway={"handshake_timeout_s": 3.0})
    gateway = await gateway_for(config)
    idle = await LineClient.connect(config.gateway.main_port)
    started = time.monotonic()
    assert await idle.closed(timeout_s=20)
    assert time.monotonic() - started < IDLE_CUT_S + 0.5
    # A robot that starts its hello at once but finishes it slowly is not idle.
    slow = await LineClient.connect(config.gateway.main_port)
    hello = b'{"type": "hello", "robot": "r1", "protocol": 1}\n'
    for i in range(0, len(hello), 8):
        await slow.send(hello[i : i + 8])
        await asyncio.sleep(0.25)  # 1.5 s in all, beyond IDLE_CUT_S
    assert (await slow.recv())["type"] == "assign"
    assert gateway.faults["handshake_timeout"] == 1


async def test_an_impostor_cannot_take_a_port_offered_to_another_address(gateway_for) -> None:
    config = make_config(["r1"], pool_size=2, gateway={"handshake_timeout_s": 3.0})
    gateway = await gateway_for(config)
    main_port = config.gateway.main_port
    for _ in range(20):
        main = await LineClient.connect(main_port)
        await main.send({"type": "hello", "robot": "r1", "protocol": 1})
        offer = await main.recv()
        main.close()
        assert offer["type"] == "assign"
        # Between offer and claim the impostor asks for r1 itself ...
        impostor = await connect_from(ATTACKER, main_port)
        await impostor.send({"type": "hello", "robot": "r1", "protocol": 1})
        answer = await impostor.recv()
        assert answer == {"type": "error", "reason": "robot 'r1' is joining from another address"}
        # ... and, knowing the session (it cannot, but say it did), tries the offered port.
        thief = await connect_from(ATTACKER, offer["port"])
        await thief.send({"type": "hello", "robot": "r1", "session": offer["session"]})
        assert (await thief.recv())["type"] == "error"
        # The real robot's claim still works.
        link = await LineClient.connect(offer["port"])
        await link.send({"type": "hello", "robot": "r1", "session": offer["session"]})
        assert (await link.recv())["type"] == "welcome"
        link.close()
        await eventually(lambda: not gateway.links["r1"].connected)
        await eventually(lambda: gateway.pool.free == gateway.pool.size)
    assert gateway.faults["joining_elsewhere"] == 20 and gateway.faults["no_session"] == 20


async def test_a_drive_storm_reaches_the_robot_paced_and_latest_wins(gateway_for) -> None:
    config = make_config(["r1"], pool_size=1, gateway={"drive_hz": 30})
    gateway = await gateway_for(config)
    link = await join(config, "r1")
    received: list[tuple[float, dict]] = []

    async def read() -> None:
        """Collect every drive command with its arrival time."""
        while (message := await link.recv(timeout_s=10)) is not None:
            if message["type"] == "drive":
                received.append((time.monotonic(), message))
            elif message["type"] == "ping":
                await link.send({"type": "pong", "id": message["id"]})

    reader = asyncio.create_task(read())
    try:
        started = time.monotonic()
        for i in range(100_000):
            assert gateway.drive("r1", 1.0 + i * 1e-5, -1.0, ttl_s=0.5) is not None
            if i % 1000 == 0:
                await asyncio.sleep(0)  # a browser's events arrive over time, not all at once
        storm_end = time.monotonic()
        storm_s = storm_end - started
        await eventually(lambda: received and received[-1][1]["left"] > 1.99)
        await asyncio.sleep(0.2)
    finally:
        reader.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await reader
        link.close()
    # Nothing queued behind the storm: after it, only the one held for its slot is sent (and at
    # most one sent during the storm's last stretch, before the reader got the loop back).
    assert sum(1 for t, _ in received if t > storm_end) <= 2, received[-5:]
    assert len(received) <= storm_s * 30 + 3, (len(received), storm_s)
    assert received[-1][1]["left"] == pytest.approx(1.0 + 99_999 * 1e-5)
    assert all(0.05 <= m["ttl_s"] <= 0.5 for _, m in received)


async def test_a_stop_cancels_a_drive_waiting_for_its_slot(gateway_for) -> None:
    config = make_config(["r1"], pool_size=1, gateway={"drive_hz": 5})
    gateway = await gateway_for(config)
    link = await join(config, "r1")
    gateway.drive("r1", 1.0, 1.0)
    gateway.drive("r1", 2.0, 2.0)  # waits for its slot (0.2 s later)
    gateway.stop_robot("r1")
    first = await link.recv_type("drive")
    assert first["left"] == 1.0
    assert (await link.recv_type("stop")) == {"type": "stop"}
    # Read on well past the waiting drive's slot: whatever comes (pings; the silent test robot is
    # cut after a few seconds, so no long wait) must not be that drive. A ceiling here would be
    # waited in full and outlast the link.
    loop = asyncio.get_running_loop()
    deadline = loop.time() + 1.0
    while (left := deadline - loop.time()) > 0:
        try:
            message = await link.recv(left)
        except TimeoutError:
            break
        if message is None:
            break
        assert message["type"] != "drive", message
    link.close()


def test_robots_without_tokens_are_named_when_the_gateway_listens_beyond_loopback() -> None:
    config = make_config(["r1", "r2", "r3"], tokens={"r2": "s3cret"})
    assert tokenless_warnings("127.0.0.1", list(config.robots)) == []
    assert tokenless_warnings("localhost", list(config.robots)) == []
    warnings = tokenless_warnings("0.0.0.0", list(config.robots))
    assert len(warnings) == 2
    assert warnings[0].startswith("robot r1 has no token") and "r3" in warnings[1]
