"""The attacks of bench/hostile.py: each runs until `until` (monotonic time) and says what it got.

Every attack comes from 127.0.0.2 or other loopback addresses; `server` is bench.hostile.Server
(its `url`, `http_port` and robot `gateway` main port).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from collections.abc import Awaitable, Callable
from typing import Any

import socketio
from aiohttp import ClientSession

from arena_robot_clients.sim import SimRobot
from tests.operator_kit import operator_cookie
from tests.raw_ws import frame, raw_socketio

ATTACKER = "127.0.0.2"
TOKEN = "hostile-bench-token"
PASSWORD = "hostile-bench-operator"
Server = Any  # bench.hostile.Server (not imported: it imports this module)


async def _open(address: str, port: int) -> tuple[asyncio.StreamReader, asyncio.StreamWriter]:
    """A TCP connection from a loopback `address`."""
    return await asyncio.open_connection("127.0.0.1", port, local_addr=(address, 0))


async def _hold(address: str, port: int, until: float, send: bytes = b"") -> int:
    """Keep one connection open (reopening it when cut) until `until`; how often it was cut."""
    cuts = 0
    while time.monotonic() < until:
        try:
            reader, writer = await _open(address, port)
        except OSError:
            await asyncio.sleep(0.05)
            continue
        if send:
            writer.write(send)
        with contextlib.suppress(TimeoutError, ConnectionError):
            async with asyncio.timeout(max(0.01, until - time.monotonic())):
                while await reader.read(65536):
                    pass
                cuts += 1
        writer.close()
        await asyncio.sleep(0.01)
    return cuts


async def idle_gateway_flood(server: Server, until: float) -> dict:
    """64 idle connections to the robot main port, reopened when cut."""
    cuts = await asyncio.gather(*(_hold(ATTACKER, server.gateway, until) for _ in range(64)))
    return {"connections_cut": sum(cuts)}


async def impostor(server: Server, until: float) -> dict:
    """`hello` as r1 without the token, and claims of every pool port, over and over."""
    welcomed = attempts = 0
    while time.monotonic() < until:
        for port in range(server.gateway, server.gateway + 4):
            attempts += 1
            with contextlib.suppress(OSError, TimeoutError):
                reader, writer = await _open(ATTACKER, port)
                writer.write(b'{"type": "hello", "robot": "r1", "protocol": 1, "session": "x"}\n')
                async with asyncio.timeout(1):
                    line = await reader.readline()
                writer.close()
                if b'"assign"' in line or b'"welcome"' in line:
                    welcomed += 1
    return {"attempts": attempts, "welcomed": welcomed}


async def drive_storm(server: Server, until: float) -> dict:
    """One browser sends drive events for r1 as fast as it can (100,000 at most); then another
    browser's single drive: how long until it reaches the robot (nothing queued ahead of it)."""
    robot = SimRobot("r1", "127.0.0.1", server.gateway, token=TOKEN, keep_commands=True)
    robot.start()
    storm = socketio.AsyncClient(reconnection=False)
    sent, dropped = 0, False
    try:
        await asyncio.wait_for(robot.connected.wait(), 5)
        # The operator may drive any robot (a player only the one its seat holds). A copy of the
        # headers for each client: engine.io's client takes the Cookie header out of the dict.
        operator = {"Cookie": await operator_cookie(server.url, PASSWORD)}
        await storm.connect(
            server.url, namespaces=["/control"], transports=["websocket"], headers=dict(operator)
        )
        first_ack = await storm.call(
            "drive", {"robot": "r1", "left": 1.0, "right": 0.5}, namespace="/control", timeout=5
        )
        started = time.monotonic()
        while sent < 100_000 and time.monotonic() < until:
            try:
                await storm.emit(
                    "drive", {"robot": "r1", "left": 1.0, "right": 0.5}, namespace="/control"
                )
            except socketio.exceptions.BadNamespaceError:
                dropped = True  # the server cut the flooding client (its pongs queued too)
                break
            sent += 1
            if sent % 100 == 0:
                await asyncio.sleep(0)  # let the client's writer (and the robot) run
        storm_s = time.monotonic() - started
        during = len(robot.commands or [])
        await asyncio.sleep(0.5)  # the flooder's silence stop may come now; the test drive after
        final = socketio.AsyncClient(reconnection=False)
        await final.connect(
            server.url, namespaces=["/control"], transports=["websocket"], headers=dict(operator)
        )
        asked = time.monotonic()
        ack = await final.call(
            "drive", {"robot": "r1", "left": 0.25, "right": 0.75}, namespace="/control", timeout=10
        )
        arrived = None
        while time.monotonic() < asked + 10:
            commands = robot.commands or []
            if commands and commands[-1].right == 0.75:
                arrived = time.monotonic() - asked
                break
            await asyncio.sleep(0.005)
        await final.disconnect()
        return {
            "events": sent,
            "storm_s": round(storm_s, 2),
            "storm_client_dropped": dropped,
            "commands_at_robot_during_storm": during,
            "commands_per_s": round(during / max(storm_s, 1e-3), 1),
            "first_drive_ack": first_ack,
            "next_drive_ack": ack,
            "next_drive_at_robot_s": None if arrived is None else round(arrived, 3),
        }
    finally:
        with contextlib.suppress(Exception):
            await storm.disconnect()
        await robot.close()


async def dns_rebinding(server: Server, until: float) -> dict:
    """Requests and Socket.IO connects naming the attacker's host."""
    headers = {"Host": f"attacker.example:{server.http_port}", "Origin": "http://attacker.example"}
    accepted = tries = 0
    async with ClientSession() as http:
        while time.monotonic() < until:
            tries += 1
            async with http.get(f"{server.url}/api/robots", headers=headers) as response:
                accepted += response.status == 200
            client = socketio.AsyncClient(reconnection=False)
            try:
                await client.connect(
                    server.url, namespaces=["/control"], transports=["websocket"], headers=headers
                )
                accepted += 1
                await client.disconnect()
            except socketio.exceptions.ConnectionError:
                pass
    return {"tries": tries, "accepted": accepted}


async def cross_site_refresh(server: Server, until: float) -> dict:
    """Form posts of the camera refresh with a foreign Origin, 50 a second."""
    accepted = tries = 0
    async with ClientSession() as http:
        while time.monotonic() < until:
            tries += 1
            async with http.post(
                f"{server.url}/api/cameras/top/refresh",
                data={"x": "1"},
                headers={"Origin": "http://attacker.example"},
            ) as response:
                accepted += response.status == 202
            await asyncio.sleep(0.02)
    return {"tries": tries, "accepted": accepted}


async def half_open_http(server: Server, until: float) -> dict:
    """2000 connections that send nothing or half a request line, from four addresses."""
    tasks = [
        _hold(f"127.0.0.{2 + i % 4}", server.http_port, until, b"GET / HTTP/1.1\r\n" if i % 2 else b"")
        for i in range(2000)
    ]  # fmt: skip
    cuts = await asyncio.gather(*tasks)
    return {"connections": 2000, "cut": sum(cuts)}


async def slow_bodies(server: Server, until: float) -> dict:
    """Socket.IO polling POSTs that declare 2 MB or 500 kB and send nothing, 200 at a time."""
    async with (
        ClientSession() as http,
        http.get(f"{server.url}/socket.io/?EIO=4&transport=polling") as r,
    ):
        sid = json.loads((await r.text())[1:])["sid"]  # fmt: skip
    answered = sent = 0

    async def one(i: int) -> None:
        """One never-finished POST; counts whether it was answered before the end."""
        nonlocal answered, sent
        while time.monotonic() < until:
            try:
                reader, writer = await _open(f"127.0.0.{2 + i % 4}", server.http_port)
            except OSError:
                await asyncio.sleep(0.05)
                continue
            length = 2_000_000 if i % 2 else 500_000
            writer.write(
                f"POST /socket.io/?EIO=4&transport=polling&sid={sid} HTTP/1.1\r\nHost: "
                f"127.0.0.1\r\nContent-Type: text/plain\r\nContent-Length: {length}\r\n\r\n4".encode()
            )
            sent += 1
            with contextlib.suppress(TimeoutError, ConnectionError):
                async with asyncio.timeout(max(0.01, until - time.monotonic())):
                    if await reader.read(100):
                        answered += 1
            writer.close()

    await asyncio.gather(*(one(i) for i in range(200)))
    return {"requests": sent, "answered": answered}


async def many_idle_connections(server: Server, until: float) -> dict:
    """Up to 20,000 idle connections from 40 addresses (each connection held until cut)."""
    opened = refused = 0
    writers = []
    try:
        for i in range(20_000):
            if time.monotonic() > until:
                break
            try:
                _, writer = await _open(f"127.0.{1 + i % 40}.9", server.http_port)
                writers.append(writer)
                opened += 1
            except OSError:
                refused += 1
            if i % 200 == 0:
                await asyncio.sleep(0)
        await asyncio.sleep(max(0.0, until - time.monotonic()))
    finally:
        for writer in writers:
            writer.close()
    return {"opened": opened, "refused_at_connect": refused}


async def malformed_socketio(server: Server, until: float) -> dict:
    """20,000 undecodable Socket.IO packets, reconnecting whenever the server drops the socket."""
    packets = drops = 0
    while packets < 20_000 and time.monotonic() < until:
        try:
            reader, writer = await raw_socketio(server.http_port, ATTACKER)
        except (OSError, asyncio.IncompleteReadError):
            await asyncio.sleep(0.05)
            continue
        writer.write(frame("40/control,"))
        try:
            for _ in range(100):
                writer.write(frame("49not-a-packet"))
                packets += 1
            await writer.drain()
            async with asyncio.timeout(2):
                while await reader.read(65536):
                    pass
            drops += 1
        except (ConnectionError, TimeoutError):
            drops += 1
        writer.close()
    return {"packets": packets, "dropped": drops}


async def state_not_reading(server: Server, until: float) -> dict:
    """50 /state clients that stop reading next to 20 that read; when the server cuts them."""
    readers = []
    for _ in range(20):
        client = socketio.AsyncClient(reconnection=False)
        await client.connect(server.url, namespaces=["/state"], transports=["websocket"])
        readers.append(client)

    async def stall() -> float | None:
        """Join /state, read nothing for 1 s, then drain: seconds until the server closed."""
        reader, writer = await raw_socketio(server.http_port, ATTACKER, rcvbuf=4096)
        writer.write(frame("40/state,"))
        started = time.monotonic()
        try:
            await asyncio.sleep(1.0)  # not reading: no pong for the server's ping
            async with asyncio.timeout(max(1.0, until + 10 - time.monotonic())):
                while await reader.read(65536):
                    pass
            return time.monotonic() - started
        except (TimeoutError, ConnectionError):
            return None
        finally:
            writer.close()

    closed = [t for t in await asyncio.gather(*(stall() for _ in range(50))) if t is not None]
    still_reading = sum(c.connected for c in readers)
    for client in readers:
        with contextlib.suppress(Exception):
            await client.disconnect()
    return {
        "stalled": 50,
        "closed": len(closed),
        "closed_after_s_max": round(max(closed), 2) if closed else None,
        "readers_still_connected": still_reading,
    }


async def gateway_garbage(server: Server, until: float) -> dict:
    """Garbage first lines on every gateway port from 16 connections at a time (a log flood)."""

    async def one() -> int:
        """Send garbage until the end; how many lines."""
        lines = 0
        while time.monotonic() < until:
            with contextlib.suppress(OSError, TimeoutError, ConnectionError):
                port = server.gateway + lines % 4
                reader, writer = await _open(ATTACKER, port)
                writer.write(b"\xff garbage " * 10 + b"\n")
                lines += 1
                async with asyncio.timeout(1):
                    await reader.read(1000)
                writer.close()
        return lines

    return {"lines": sum(await asyncio.gather(*(one() for _ in range(16))))}


ATTACKS: dict[str, Callable[[Server, float], Awaitable[dict]]] = {
    "idle_gateway_flood": idle_gateway_flood,
    "impostor": impostor,
    "drive_storm": drive_storm,
    "dns_rebinding": dns_rebinding,
    "cross_site_refresh": cross_site_refresh,
    "half_open_http": half_open_http,
    "slow_bodies": slow_bodies,
    "many_idle_connections": many_idle_connections,
    "malformed_socketio": malformed_socketio,
    "state_not_reading": state_not_reading,
    "gateway_garbage": gateway_garbage,
}
