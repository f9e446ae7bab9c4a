"""Hostile input at every entry point of the real server: each gets a clear error, nothing dies.

One real app (aiohttp + Socket.IO + gateway + camera task + PostgreSQL) per test, on loopback
ports picked at run time. After every barrage the server must still serve: `/health` ok, a
well-formed request answered, the long-lived tasks alive and the camera still counting frames.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import socketio
from aiohttp import WSCloseCode, WSMsgType, web

from arena.app.keys import CONTROL, ROBOTS, SIO
from arena.hub.engine import MAX_MESSAGE_BYTES
from arena.sim.ipwebcam.server import IpWebcamSim
from arena.sim.overhead.scenario import benchmark_spec
from arena.sim.overhead.scene import SceneRenderer
from arena_robot_clients.sim import SimRobot
from tests.live_kit import LiveArena, arena_server
from tests.operator_kit import PASSWORD, operator_cookie
from tests.polling import eventually
from tests.robots_kit import LineClient, join

# A small scene keeps decoding and detection cheap: two robots standing around the origin marker.
SPEC = benchmark_spec(robots=2, standing=2, width=960, height=540, focal_px=700.0)
CAMERA = "top"


@dataclass(frozen=True)
class Scene:
    """The overhead camera's renderer and two JPEG frames of its scene."""

    renderer: SceneRenderer
    frames: list[bytes]


@pytest.fixture(scope="module")
def scene() -> Scene:
    """The renderer (for its calibration) and two good JPEG frames of the scene."""
    renderer = SceneRenderer(SPEC)
    return Scene(renderer, [renderer.encode(renderer.render(0.0)) for _ in range(2)])


@pytest.fixture
async def live(pg_database: str, tmp_path: Path, scene) -> AsyncIterator[LiveArena]:
    """The real server with an IP Webcam simulator as its camera."""
    camera = IpWebcamSim(scene.frames, fps=20)
    await camera.start()
    try:
        async with arena_server(
            tmp_path, pg_database, scene.renderer, f"{camera.url}/video", 4
        ) as lv:
            await lv.wait_camera(lambda s: s["frames"] > 0)
            yield lv
    finally:
        await camera.stop()


LONG_LIVED = (
    "emitter",
    "tracker staleness",
    f"camera {CAMERA}",
    f"camera stats {CAMERA}",
)


def alive_tasks(live: LiveArena) -> set[str]:
    """Names of the app's long-lived tasks that are still running."""
    names = {t.get_name() for t in asyncio.all_tasks() if not t.done()}
    wanted = (*LONG_LIVED, f"frames {live.camera_url}")
    return {n for n in wanted if n in names}


async def assert_serving(live: LiveArena) -> None:
    """Health ok, good requests answered, every long-lived task alive, the camera counting."""
    status, health = await live.get_json("/health")
    assert status == 200 and health["status"] == "ok" and health["database"] == "ok", health
    status, scores = await live.get_json("/api/highscores?players=1&limit=5")
    assert status == 200 and scores["scores"] == [], scores
    status, go = await live.get_json("/agentGo/1")
    assert (status, go) == (200, {"ready": 0})
    assert alive_tasks(live) == {*LONG_LIVED, f"frames {live.camera_url}"}
    assert live.app[ROBOTS].gateway.running
    frames = (await live.camera_stats())["frames"]
    await live.wait_camera(lambda s: s["frames"] > frames, timeout_s=20)


async def expect_error(
    live: LiveArena, method: str, path: str, status: int | tuple[int, ...], reason: str = "", **kw
) -> None:
    """`method path` is answered with `status` and a JSON `{"error": ...}` containing `reason`."""
    statuses = (status,) if isinstance(status, int) else status
    async with live.http.request(method, live.url(path), **kw) as response:
        text = await response.text()
        assert response.status in statuses, (method, path[:80], response.status, text[:200])
        assert response.content_type == "application/json", (path[:80], text[:200])
        error = json.loads(text)["error"]
    assert isinstance(error, str) and reason in error, (path[:80], error)


# ----- REST -------------------------------------------------------------------------------


async def test_rest_api_refuses_absurd_queries_names_and_paths(live: LiveArena) -> None:
    huge = "9" * 5000
    cases = [
        ("/api/highscores?players=99999999999999999999999", "not an integer"),
        ("/api/highscores?players=-1", "outside 1..10"),
        ("/api/highscores?players=0", "outside 1..10"),
        ("/api/highscores?players=1.5", "not an integer"),
        ("/api/highscores?players=nan", "not an integer"),
        ("/api/highscores?players=%EF%BC%91", "not an integer"),  # fullwidth digit one
        ("/api/highscores?players=%D9%A1", "not an integer"),  # Arabic-Indic one
        ("/api/highscores?players=1_0", "not an integer"),
        ("/api/highscores?players=%201", "not an integer"),
        (f"/api/highscores?players={huge}", "not an integer"),
        ("/api/highscores?players=1&players=2", "given 2 times"),
        ("/api/highscores?limit=0", "outside 1..100"),
        ("/api/highscores?limit=101", "outside 1..100"),
        ("/api/highscores?limit=1e3", "not an integer"),
        ("/api/highscores?period=%F0%9F%92%A9", "is not 'all' or 'today'"),
        ("/api/highscores?period=today&period=all", "given 2 times"),
        ("/api/highscores?period=%00", "is not 'all' or 'today'"),
        ("/api/statistics?players=-99999999999", "outside 1..10"),
        ("/api/statistics?players=inf", "not an integer"),
        (f"/api/statistics?players={huge}", "not an integer"),
    ]
    for path, reason in cases:
        await expect_error(live, "GET", path, 400, reason)
    # Refreshing a camera's world frame is the operator's: refused before the name is looked at.
    await expect_error(live, "POST", f"/api/cameras/{CAMERA}/refresh", 403, "operator login")
    await expect_error(live, "POST", "/api/cameras/nope/refresh", 403, "operator login")
    async with live.http.post(
        live.url("/api/operator/login"), json={"password": PASSWORD}
    ) as response:
        assert response.status == 200, await response.text()
    # Unknown names and wrong methods are JSON errors too, never plain-text pages.
    await expect_error(live, "POST", "/api/cameras/nope/refresh", 404, "no camera named 'nope'")
    await expect_error(live, "POST", "/api/cameras/%F0%9F%93%B7/refresh", 404, "no camera named")
    await expect_error(live, "POST", f"/api/cameras/{'x' * 6000}/refresh", 404, "no camera")
    await expect_error(live, "GET", f"/api/cameras/{CAMERA}/refresh", 405, "Not Allowed")
    await expect_error(live, "DELETE", "/api/robots", 405, "Not Allowed")
    await expect_error(live, "GET", "/api/nothing-here", 404, "Not Found")
    await expect_error(live, "GET", f"/api/{'a/' * 3000}", 404, "Not Found")
    # Beyond aiohttp's request-line limit the HTTP parser itself says 400 (not JSON: no route).
    async with live.http.get(live.url("/api/robots?" + "x" * 20000)) as response:
        assert response.status in (400, 414)
    # Static files: traversal and names the file system refuses are plain 404s, not 500s.
    for path in (
        "/static/../../etc/passwd",
        "/static/%2e%2e/%2e%2e/etc/passwd",
        "/static/..%2f..%2fetc%2fpasswd",
        "/static/" + "a" * 5000,
        "/static/" + "a/" * 3000,
        "/static/%00",
    ):
        async with live.http.get(live.url(path)) as response:
            assert response.status in (400, 403, 404), (path[:60], response.status)
    # Extra, repeated and odd parameters on the parameterless routes change nothing.
    for path in ("/api/cameras?x=1&x=2&%FF=%00", "/api/robots?robot=" + "r" * 4000):
        status, body = await live.get_json(path)
        assert status == 200, body
    async with live.http.post(live.url(f"/api/cameras/{CAMERA}/refresh?x=99e999")) as response:
        assert response.status == 202
        assert await response.json() == {"camera": CAMERA, "refreshing": True}
    status, robots = await live.get_json("/api/robots")
    assert [r["name"] for r in robots["robots"]] == ["r1", "r2"]
    await assert_serving(live)


# ----- microcontroller API ----------------------------------------------------------------


async def test_microcontroller_api_refuses_bad_ids_bodies_and_numbers(live: LiveArena) -> None:
    big_int = "1" + "0" * 400  # a valid JSON number that no float can hold
    for path, status, reason in [
        ("/agents/99999999999999999999999", 400, "not a positive integer"),
        ("/agents/-1", 400, "not a positive integer"),
        ("/agents/1.0", 400, "not a positive integer"),
        ("/agents/%C2%B2", 400, "not a positive integer"),  # '²' passes str.isdigit()
        ("/agents/%D9%A1", 400, "not a positive integer"),  # '١' would read as agent 1
        ("/agents/0", 404, "unknown agent 0"),
        ("/agents/77", 404, "unknown agent 77"),
        ("/goal1/-1", 400, "not a positive integer"),
        ("/goal1/%C2%B2", 400, "not a positive integer"),
        ("/goal1/99999999999", 400, "not a positive integer"),
        ("/goal1/999999", 404, "does not exist"),
        ("/goal%C2%B2/1", 400, "not a positive integer"),
        ("/goal99/1", 404, "unknown agent 99"),
        ("/agentGo/2", 404, "unknown mission"),
        ("/agentGo/%C2%B2", 404, "unknown mission"),
        (f"/agentGo/{'9' * 5000}", 404, "unknown mission"),
        ("/agentGo/-1", 404, "unknown mission"),
    ]:
        await expect_error(live, "GET", path, status, reason)
    status, body = await live.get_json("/agents/1")  # not located yet, or located: both clear
    assert (status == 503 and "not been located" in body["error"]) or status == 200, body

    local_cases: list[tuple[bytes, str]] = [
        (b"", "not valid JSON"),
        (b"position=1,2,3", "not valid JSON"),
        (b"\xff\xfe\x00", "not UTF-8"),
        (b"null", "JSON object"),
        (b'"position"', "JSON object"),
        (b'{"position": null}', "[x, y, theta]"),
        (b'{"position": {"x": 1}}', "[x, y, theta]"),
        (b'{"position": [1, 2, 3, 4]}', "[x, y, theta]"),
        (b'{"position": [NaN, 0, 0]}', "x must be finite"),
        (b'{"position": [0, Infinity, 0]}', "y must be finite"),
        (b'{"position": [0, 0, -Infinity]}', "theta must be finite"),
        (b'{"position": [1e400, 0, 0]}', "x must be finite"),
        (b'{"position": [' + big_int.encode() + b", 0, 0]}", "x must be within +-1000"),
        (b'{"position": [0, -' + big_int.encode() + b", 0]}", "y must be within +-1000"),
        (b'{"position": [0, 0, 101]}', "theta must be within +-100"),
        (b'{"position": [[0], 0, 0]}', "x must be a number"),
        (b'{"position": [' + b"[" * 400 + b"]" * 400 + b", 0, 0]}", "x must be a number"),
        (b'{"position": [0, 0, 0], "id": ' + big_int.encode() + b"}", "does not match"),
        (b'{"position": [0, 0, 0], "id": "1"}', "does not match"),
        (b"[" * 500 + b"]" * 500, "JSON object"),
        (b'{"position": [0, 0, 0], "pad": "' + b"x" * 5000 + b'"}', "larger than 1024"),
    ]
    for body, reason in local_cases:
        for content_type in ("application/json", "text/plain", "multipart/form-data; boundary=x"):
            await expect_error(
                live, "PUT", "/agentsLocal/1", 400, reason, data=body,
                headers={"Content-Type": content_type},
            )  # fmt: skip
    # A body declared larger than the route's limit is refused before it is read; one over what
    # any route takes (1 MB) before anything of the app runs, with 413.
    await expect_error(live, "PUT", "/agentsLocal/1", 400, "larger than 1024", data=b"{}" * 1000)
    await expect_error(live, "PUT", "/agentsLocal/1", 413, "over the 1048576", data=b"{}" * 600_000)
    await expect_error(live, "PUT", "/agentsLocal/12345678901", 400, "not a positive integer")
    await expect_error(live, "PUT", "/agentsLocal/9", 404, "unknown agent 9", json={})
    await expect_error(live, "POST", "/agentsLocal/1", 405, "Not Allowed", json={})
    await expect_error(live, "DELETE", "/agentReady/1", 405, "Not Allowed")

    for body in (
        b'{"ready": 2}',
        b'{"ready": "1"}',
        b'{"ready": 1.0}',
        b'{"ready": NaN}',
        b'{"ready": [1]}',
        b'{"ready": {"ready": 1}}',
        b'{"ready": ' + big_int.encode() + b"}",
        b'{"ready": null}',
        b"{}",
        b"1",
    ):
        await expect_error(live, "PUT", "/agentReady/1", 400, "", data=body)
    status, go = await live.get_json("/agentGo/1")
    assert (status, go) == (200, {"ready": 0})  # none of that made agent 1 ready

    # A well-formed request still works, and the refused ones left no trace.
    async with live.http.put(
        live.url("/agentsLocal/1"), json={"id": 1, "position": [0.5, -0.25, 3.0]}
    ) as response:
        assert response.status == 200
        assert await response.json() == {"id": 1, "position": [0.5, -0.25, 3.0]}
    await assert_serving(live)


async def test_a_body_written_after_the_headers_is_read_whole(live: LiveArena) -> None:
    """Microcontrollers often print the headers, then the body: both halves must count."""
    body = b'{"position": [0.125, 0.5, 1.5]}'
    reader, writer = await asyncio.open_connection("127.0.0.1", live.server.port)
    try:
        writer.write(
            b"PUT /agentsLocal/2 HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
            b"Connection: close\r\nContent-Length: " + str(len(body)).encode() + b"\r\n\r\n"
        )
        await writer.drain()
        await asyncio.sleep(0.1)
        for i in range(0, len(body), 8):  # and the body itself dribbles in
            writer.write(body[i : i + 8])
            await writer.drain()
            await asyncio.sleep(0.02)
        async with asyncio.timeout(3):
            answer = await reader.read()
    finally:
        writer.close()
    head, _, payload = answer.partition(b"\r\n\r\n")
    assert head.startswith(b"HTTP/1.1 200"), answer[:300]
    assert json.loads(payload) == {"id": 2, "position": [0.125, 0.5, 1.5]}


# ----- Socket.IO ----------------------------------------------------------------------------


async def sio_client(
    live: LiveArena, namespaces: list[str], operator: bool = True
) -> socketio.AsyncClient:
    """A Socket.IO client connected to `namespaces` (websocket transport), signed in as the
    operator (who may drive any robot) unless `operator` is False."""
    cookie = await operator_cookie(live.url("")) if operator else None
    client = socketio.AsyncClient(reconnection=False)
    await client.connect(
        live.url("/"),
        namespaces=namespaces,
        transports=["websocket"],
        headers={"Cookie": cookie} if cookie else {},
    )
    return client


async def test_socketio_bad_events_are_answered_and_a_vanished_browser_stops_its_robot(
    live: LiveArena,
) -> None:
    robot = SimRobot("r1", "127.0.0.1", live.config.gateway.main_port, keep_commands=True)
    robot.start()
    client = await sio_client(live, ["/control", "/state"])
    try:
        await asyncio.wait_for(robot.connected.wait(), 5)
        control = live.app[CONTROL]
        big = 10**90  # python-socketio decodes integers of up to 100 characters
        cases: list[tuple[Any, str]] = [
            (None, "drive needs"),
            ("r1", "drive needs"),
            ([1, 2], "drive needs"),
            (5, "drive needs"),
            ({}, "unknown robot"),
            ({"robot": None, "left": 1, "right": 1}, "unknown robot"),
            ({"robot": ["r1"], "left": 1, "right": 1}, "unknown robot"),
            ({"robot": {"name": "r1"}, "left": 1, "right": 1}, "unknown robot"),
            ({"robot": "x" * 50_000, "left": 1, "right": 1}, "unknown robot"),
            ({"robot": "r1\x00", "left": 1, "right": 1}, "unknown robot"),
            ({"robot": "r1"}, "left must be a number"),
            ({"robot": "r1", "left": 1}, "right must be a number"),
            ({"robot": "r1", "left": "1", "right": 1}, "left must be a number"),
            ({"robot": "r1", "left": None, "right": 1}, "left must be a number"),
            ({"robot": "r1", "left": [1], "right": 1}, "left must be a number"),
            ({"robot": "r1", "left": False, "right": 1}, "left must be a number"),
            ({"robot": "r1", "left": math.nan, "right": 1}, "left must be finite"),
            ({"robot": "r1", "left": 1, "right": math.inf}, "right must be finite"),
            ({"robot": "r1", "left": -math.inf, "right": 1}, "left must be finite"),
            ({"robot": "r1", "left": big, "right": 1}, "left must be within"),
            ({"robot": "r1", "left": 1, "right": -big}, "right must be within"),
            ({"robot": "r1", "left": 1e300, "right": 1}, "left must be within"),
        ]
        for data, reason in cases:
            ack = await client.call("drive", data, namespace="/control", timeout=2)
            assert ack["ok"] is False and reason in ack["error"], (str(data)[:80], ack)
        # Integers of more than 100 digits: python-socketio drops the packet; the link stays.
        await client.emit("drive", {"robot": "r1", "left": 10**400}, namespace="/control")
        # No payload, several payloads, unknown events: answered, not raised.
        ack = await client.call("drive", namespace="/control", timeout=2)
        assert ack["ok"] is False and "drive needs" in ack["error"]
        ack = await client.call("drive", ("r1", 1, 2), namespace="/control", timeout=2)
        assert ack["ok"] is False and "drive needs" in ack["error"]
        ack = await client.call("stop", (1, 2, 3), namespace="/control", timeout=2)
        assert ack == {"ok": False}  # this browser drives nothing
        for event in ("warp", "__init__", "_release", "close", "x" * 10_000):
            ack = await client.call(event, {"robot": "r1"}, namespace="/control", timeout=2)
            assert ack["ok"] is False and "unknown event" in ack["error"], ack
        assert robot.commands == []  # nothing of that reached the robot
        # /state takes no events: junk there is ignored and the snapshot still comes.
        for junk in (None, [1] * 1000, {"a": math.nan}, "x" * 10_000):
            await client.emit("diff", junk, namespace="/state")
            await client.emit("snapshot", junk, namespace="/state")
        # An unknown namespace is refused; the connection and the server carry on.
        stranger = socketio.AsyncClient(reconnection=False)
        with pytest.raises(socketio.exceptions.ConnectionError):
            await stranger.connect(live.url("/"), namespaces=["/admin"], transports=["websocket"])
        await stranger.disconnect()

        # A flood of events: the flooding client is dropped (more than 200 packets a second),
        # a browser that connects after it is served as before.
        with contextlib.suppress(socketio.exceptions.BadNamespaceError):
            for i in range(1500):
                payload = {"robot": "r1", "left": "x"} if i % 2 else [i] * 50
                await client.emit("drive", payload, namespace="/control")
            for _ in range(200):
                await client.emit("warp", None, namespace="/control")
        await eventually(lambda: live.app[SIO].dropped_flooding == 1, timeout_s=20)
        await eventually(lambda: not client.connected, timeout_s=20)
        client = await sio_client(live, ["/control"])
        ack = await client.call(
            "drive", {"robot": "r1", "left": 2.0, "right": 2.0}, namespace="/control", timeout=5
        )
        assert ack == {"ok": True}
        await eventually(lambda: robot.wheels == (2.0, 2.0), timeout_s=20)

        # The browser vanishes without a goodbye (transport cut): its robot is stopped.
        stops = robot.stops
        # No engine.io close packet, no websocket close frame: the TCP connection just dies.
        client.eio.ws._conn.transport.abort()
        await eventually(lambda: robot.stops > stops, timeout_s=20)
        assert robot.wheels == (0.0, 0.0)
        await eventually(lambda: not control._driving, timeout_s=20)
    finally:
        with contextlib.suppress(Exception):
            await client.disconnect()
        await robot.close()
    # A new browser drives again: nothing is latched or broken.
    again = await sio_client(live, ["/control"])
    try:
        robot2 = SimRobot("r2", "127.0.0.1", live.config.gateway.main_port)
        robot2.start()
        await asyncio.wait_for(robot2.connected.wait(), 5)
        ack = await again.call(
            "drive", {"robot": "r2", "left": 1, "right": -1}, namespace="/control", timeout=2
        )
        assert ack == {"ok": True}
        await robot2.close()
    finally:
        await again.disconnect()
    await assert_serving(live)


async def test_raw_socketio_packets_that_break_the_protocol_are_dropped(live: LiveArena) -> None:
    """Packets no client library would send: python-socketio drops them, the link survives."""
    url = live.url("/socket.io/?EIO=4&transport=websocket")
    async with live.http.ws_connect(url) as ws:
        assert (await ws.receive_str()).startswith("0{")
        await ws.send_str("40/control,")
        assert (await ws.receive_str()).startswith("40/control,")
        for junk in (
            "42/control,[[1],2]",
            '42/control,[{"a":1}]',
            "42/control,[null]",
            "42/control,[]",
            "42/control,{}",
            '42/control,"drive"',
            "42/control,[" + "[" * 5000 + "]" * 5000 + "]",
            "42/control,[1e999]",
            "4x",
            "49/control,",
            "43/control,[]",
            "45-/control,[]",
            "41/nope,",
            '42/nope,["drive"]',
            "4" + "x" * 50_000,
        ):
            await ws.send_str(junk)
        # Event names that are not strings are answered like unknown events.
        await ws.send_str('42/control,1[5,{"robot":"r1"}]')
        await ws.send_str('42/control,2["drive",{"robot":"r1","left":1e999,"right":0}]')
        answers: dict[str, Any] = {}
        async with asyncio.timeout(5):
            while len(answers) < 2:
                text = await ws.receive_str()
                if text.startswith(("43/control,1[", "43/control,2[")):
                    answers[text[11]] = json.loads(text[12:])[0]
        assert answers["1"]["ok"] is False and "unknown event 'int'" in answers["1"]["error"]
        assert answers["2"] == {"ok": False, "error": "left must be finite"}
    # A message over MAX_MESSAGE_BYTES ends that websocket (1009: too big); the server serves on.
    async with live.http.ws_connect(url) as ws:
        assert (await ws.receive_str()).startswith("0{")
        await ws.send_str("4" + "x" * MAX_MESSAGE_BYTES)
        async with asyncio.timeout(5):
            while (message := await ws.receive()).type == WSMsgType.TEXT:
                pass
        assert ws.close_code == WSCloseCode.MESSAGE_TOO_BIG, message
    await assert_serving(live)


# ----- robot TCP gateway (what tests/test_robots_faults.py does not cover) ---------------


async def test_robot_numbers_too_large_for_a_float_are_errors_not_crashes(live: LiveArena) -> None:
    gateway = live.app[ROBOTS].gateway
    big = "1" + "0" * 400
    link = await join(live.config, "r1")
    try:
        for line in (
            '{"type": "odometry", "t": ' + big + ', "omega_left": 0, "omega_right": 0}',
            '{"type": "odometry", "t": 1, "omega_left": -' + big + ', "omega_right": 0}',
            '{"type": "status", "battery": ' + big + "}",
            '{"type": "odometry", "t": 1, "omega_left": 1e400, "omega_right": 0}',
            '{"type": "pong", "id": ' + big + "}",  # an integer: echoed ids may be anything
        ):
            await link.send(line.encode() + b"\n")
        reasons = [(await link.recv_type("error"))["reason"] for _ in range(4)]
        assert reasons == [
            "'t' must be finite",
            "'omega_left' must be finite",
            "'battery' must be finite",
            "'omega_left' must be finite",
        ]
        await link.send({"type": "odometry", "t": 2.0, "omega_left": 1.5, "omega_right": 0.5})
        await link.send({"type": "pong"})
        await eventually(lambda: gateway.links["r1"].messages >= 3)
        state = gateway.links["r1"]
        assert state.connected and state.errors == 4
    finally:
        link.close()
    # The same numbers in a handshake are an error line, not an unhandled exception.
    main = await LineClient.connect(live.config.gateway.main_port)
    await main.send(('{"type": "hello", "robot": "r2", "protocol": ' + big + "}\n").encode())
    assert "not supported" in (await main.recv())["reason"]
    assert await main.closed()
    main = await LineClient.connect(live.config.gateway.main_port)
    await main.send(
        ('{"type": "odometry", "t": ' + big + ', "omega_left": 0, "omega_right": 0}\n').encode()
    )
    assert (await main.recv())["reason"] == "'t' must be finite"
    assert await main.closed()
    await eventually(lambda: gateway.pending_handshakes == 0)
    await assert_serving(live)


# ----- camera -----------------------------------------------------------------------------

BOUNDARY = b"hostileBoundary"


def _part(body: bytes, length: str | None = "auto", extra: bytes = b"") -> bytes:
    """One multipart part with `length` as its Content-Length header (None: no header)."""
    head = b"--" + BOUNDARY + b"\r\nContent-Type: image/jpeg\r\n" + extra
    if length == "auto":
        length = str(len(body))
    if length is not None:
        head += b"Content-Length: " + length.encode() + b"\r\n"
    return head + b"\r\n" + body + b"\r\n"


def _jpeg(width: int, height: int) -> bytes:
    """A plain grey JPEG of the given size."""
    ok, data = cv2.imencode(".jpg", np.full((height, width), 128, np.uint8))
    assert ok
    return data.tobytes()


def _absurd_size_jpeg() -> bytes:
    """A well-framed JPEG whose header claims 65535 x 65535 pixels."""
    data = bytearray(_jpeg(16, 16))
    sof = data.find(b"\xff\xc0")
    data[sof + 5 : sof + 9] = b"\xff\xff\xff\xff"
    return bytes(data)


def hostile_parts() -> list[tuple[bytes, float]]:
    """The bad stream, as (bytes, pause after) pairs: every kind of broken part there is."""
    mb = 1024 * 1024
    truncated = _jpeg(960, 540)
    truncated = truncated[: len(truncated) // 2]
    # A JPEG header, start of scan, then 50 MB of entropy data that never ends the image.
    endless = _jpeg(16, 16)
    endless = endless[: endless.find(b"\xff\xda") + 14] + b"\x00" * (50 * mb)
    return [
        (_part(b"garbage" * 20), 0.0),  # not a JPEG
        (_part(b"no length, no jpeg" * 10, length=None), 0.0),
        (_part(truncated), 0.3),  # a truncated JPEG with an honest length
        (_part(b"\x00" * (50 * mb), length=str(50 * mb)), 0.0),  # 50 MB part
        (_part(endless, length=None), 0.0),  # 50 MB part without a length
        (_part(_jpeg(16, 16), length="-5"), 0.0),
        (_part(_jpeg(16, 16), length="99999999999999999999999"), 0.0),
        (_part(_jpeg(16, 16), length="0"), 0.0),
        (_part(_jpeg(16, 16), length="1e3"), 0.0),
        (_part(b"", extra=b"X-Pad: " + b"p" * 10_000 + b"\r\n"), 0.0),  # endless headers
        (_part(_absurd_size_jpeg()), 0.3),  # decodes to nothing
        (_part(_jpeg(640, 640)), 0.3),  # wrong resolution for the calibration
        (b"\r\n--" + BOUNDARY + b"--garbage-after-close\r\n\xff\xd8\xff" * 100, 0.0),
    ]


class HostileCamera:
    """An MJPEG server whose `mode` the test switches: good, hostile (then garbage), stall."""

    def __init__(self, good: list[bytes]) -> None:
        """Serve `good` frames in turn while in mode "good"."""
        self.good = good
        self.mode = "good"
        self.connections = 0
        self._runner: web.AppRunner | None = None
        self.url = ""

    async def start(self) -> None:
        """Listen on a free loopback port."""
        app = web.Application()
        app.router.add_get("/video", self._video)
        self._runner = web.AppRunner(app, handle_signals=False, shutdown_timeout=0.2)
        await self._runner.setup()
        site = web.TCPSite(self._runner, "127.0.0.1", 0)
        await site.start()
        port = site._server.sockets[0].getsockname()[1]  # type: ignore[union-attr]
        self.url = f"http://127.0.0.1:{port}/video"

    async def stop(self) -> None:
        """Stop serving."""
        if self._runner is not None:
            await self._runner.cleanup()

    async def _video(self, request: web.Request) -> web.StreamResponse:
        """The stream, following `mode` as it changes."""
        self.connections += 1
        response = web.StreamResponse()
        response.headers["Content-Type"] = (
            f"multipart/x-mixed-replace; boundary={BOUNDARY.decode()}"
        )
        await response.prepare(request)
        index = 0
        with contextlib.suppress(ConnectionError):
            while True:
                if self.mode == "good":
                    await response.write(_part(self.good[index % len(self.good)]))
                    index += 1
                    await asyncio.sleep(0.05)
                elif self.mode == "hostile":
                    for data, pause in hostile_parts():
                        for i in range(0, len(data), 4 * 1024 * 1024):
                            await response.write(data[i : i + 4 * 1024 * 1024])
                        await asyncio.sleep(pause)
                    self.mode = "garbage"
                elif self.mode == "garbage":
                    await response.write(_part(b"not a jpeg at all" * 5))
                    await asyncio.sleep(0.05)
                else:  # stall: half a part, then silence (the next connection is good again)
                    self.mode = "good"
                    await response.write(_part(self.good[0])[:5000])
                    await asyncio.sleep(8)
                    return response
        return response


@pytest.mark.slow
async def test_camera_survives_a_hostile_stream_reports_it_and_recovers(
    pg_database: str, tmp_path: Path, scene
) -> None:
    camera = HostileCamera(scene.frames)
    await camera.start()
    try:
        async with arena_server(tmp_path, pg_database, scene.renderer, camera.url, 4) as live:
            locked = await live.wait_camera(lambda s: s["origin_locked"] and s["status"] == "ok")
            assert locked["bad_parts"] == 0 and locked["bad_frames"] == 0

            camera.mode = "hostile"
            bad = await live.wait_camera(
                lambda s: s["status"] == "bad stream" and s["bad_frames"] >= 3,
                timeout_s=15.0,
            )
            assert bad["bad_parts"] >= 9, bad  # every broken part counted
            assert bad["detail"].endswith("unusable parts since the last frame"), bad
            assert bad["errors"] == 0  # nothing raised inside the camera task
            assert bad["source_status"] == "streaming"
            assert alive_tasks(live) == {*LONG_LIVED, f"frames {live.camera_url}"}

            camera.mode = "good"
            frames_then = bad["frames"]
            recovered = await live.wait_camera(
                lambda s: s["status"] == "ok" and s["frames"] > frames_then + 5
            )
            assert recovered["origin_locked"] and recovered["fps"] > 0
            assert camera.connections == 1  # all of that on one connection, no reconnect

            camera.mode = "stall"
            offline = await live.wait_camera(lambda s: s["status"] == "offline", timeout_s=20)
            assert offline["reconnects"] >= 1
            back = await live.wait_camera(
                lambda s: s["status"] == "ok" and s["frames"] > offline["frames"] + 5,
                timeout_s=20,
            )
            assert camera.connections == 2 and back["errors"] == 0
            await assert_serving(live)
    finally:
        await camera.stop()
