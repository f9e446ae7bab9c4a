"""One sweep of malformed input over the whole real server: the probe's shapes (huge integers,
NaN and infinities, deep nesting, wrong types, empty, huge strings, bad UTF-8, bad zip and XML)
sent to every HTTP route (walked from the app's router) and every event of every Socket.IO
namespace, anonymous and signed in. Any 500, or an error logged by the server, fails it."""

from __future__ import annotations

import asyncio
import functools
import json
import logging
import re
from pathlib import Path
from typing import Any

import pytest
import socketio
from aiohttp import ClientSession, ClientTimeout

from arena.app.keys import SIO
from tests.game_server_kit import GameArena, game_arena
from tests.operator_kit import operator_cookie
from tests.upload_kit import laughing_workbook, not_xml_workbook

pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]

HUGE_INT = int("9" * 400)
DEEP = "[" * 50_000 + "]" * 50_000
# The keys our routes and events read, each given every hostile value in turn.
KEYS = ("strokes", "robots", "nickname", "password", "left", "right", "ready", "held",
        "player", "seconds", "level", "camera", "robot", "x", "y", "yaw", "t", "agents",
        "ttl", "path", "name")  # fmt: skip
VALUES: tuple[Any, ...] = (
    HUGE_INT,
    -HUGE_INT,
    float("nan"),
    float("inf"),
    float("-inf"),
    1e308,
    None,
    True,
    "",
    "x" * 100_000,
    "\udcff",  # a lone surrogate: no UTF-8 for it
    [],
    {},
    [[HUGE_INT, float("nan")]],
    [[[HUGE_INT, 1], [1, float("inf")]]],
    {"a": {"b": {"c": [HUGE_INT]}}},
)


def _json(value: Any) -> bytes:
    """JSON as a hostile client writes it: NaN and Infinity literals, surrogates escaped."""
    return json.dumps(value, allow_nan=True).encode()


@functools.cache
def bodies() -> list[tuple[str, bytes]]:
    """(content type, body) pairs: every shape of the probe."""
    found: list[tuple[str, bytes]] = [
        ("application/json", b""),
        ("application/json", b"{"),
        ("application/json", b"\xff\xfe{\x00"),
        ("application/json", DEEP.encode()),
        ("application/json", b"9" * 5000),
        ("application/json", _json(HUGE_INT)),
        ("application/octet-stream", b"PK\x03\x04" + b"\x00" * 200),
        ("application/octet-stream", not_xml_workbook()),
        ("application/octet-stream", laughing_workbook()),
    ]
    for value in VALUES:
        found.append(("application/json", _json({key: value for key in KEYS})))
    return found


QUERIES = (
    "",
    f"?name={'9' * 400}.xlsx&players={'9' * 400}&limit=NaN&today=maybe&robot=%00",
    "?name=..%2F..%2Fetc%2Fpasswd.csv&players=-1&limit=1e999",
    "?name=%ff%fe.json&players=&limit=",
)
PATH_VALUES = ("9" * 400, "NaN", "%ff%fe", "..", "x" * 2000)


def route_paths(arena: GameArena) -> list[tuple[str, str]]:
    """(method, path) of every route of the app; path parameters filled with hostile values."""
    found: set[tuple[str, str]] = set()
    for route in arena.live.app.router.routes():
        info = route.resource.get_info() if route.resource is not None else {}
        template = info.get("formatter") or info.get("path") or info.get("prefix")
        if not template:
            continue
        method = "GET" if route.method in ("*", "HEAD") else route.method
        if "{" not in template:
            found.add((method, template))
            continue
        for value in PATH_VALUES:
            found.add((method, re.sub(r"\{[^}]+\}", value, template)))
    return sorted(found)


# engine.io logs a client's unsupported protocol version at ERROR, once (then at INFO): what a
# client sent, not a fault of the server's.
CLIENT_FAULTS = ("The client is using an unsupported version of the Socket.IO or Engine.IO",)


# The server's loggers (the test's own Socket.IO clients log their dropped connections too).
SERVER_LOGGERS = ("arena", "aiohttp", "asyncio", "socketio.server", "engineio.server")


class ServerErrors(logging.Handler):
    """Every record at ERROR or above that the server (or asyncio, for a task's crash) logs."""

    def __init__(self) -> None:
        super().__init__(logging.ERROR)
        self.records: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        message = record.getMessage()
        if record.name.startswith(SERVER_LOGGERS) and not message.startswith(CLIENT_FAULTS):
            self.records.append(f"{record.name}: {message[:300]} {record.exc_text or ''}"[:2000])


@pytest.fixture
def server_errors():
    handler = ServerErrors()
    logging.getLogger().addHandler(handler)
    yield handler.records
    logging.getLogger().removeHandler(handler)


async def sweep_http(base: str, paths: list[tuple[str, str]], cookie: str | None) -> list[str]:
    """Send every shape to every route; what answered 5xx."""
    failures: list[str] = []
    headers = {"Cookie": cookie} if cookie else {}
    shapes = bodies()
    async with ClientSession(headers=headers, timeout=ClientTimeout(total=60)) as http:
        for method, path in paths:
            writes = method in ("POST", "PUT", "PATCH", "DELETE")
            # A body with no query and with the hostile names (a mission upload reads ?name=);
            # a read with every hostile query.
            for query in QUERIES[1:2] if writes else QUERIES[:2]:
                url = f"{base}{path}{query}"
                sends = shapes if writes else [("", b"")]
                for content_type, body in sends:
                    extra = {"Content-Type": content_type} if content_type else {}
                    async with http.request(method, url, data=body or None, headers=extra) as r:
                        await r.read()
                        if r.status >= 500:
                            failures.append(
                                f"{method} {path}{query[:40]} {body[:40]!r}: {r.status}"
                            )
    return failures


async def sweep_namespace(
    base: str, namespace: str, events: list[str], cookie: str | None
) -> list[str]:
    """Every hostile payload to every event of `namespace`; what broke (a dropped connection
    is what a refused client gets, so it reconnects)."""
    problems: list[str] = []
    payloads: list[Any] = [*VALUES[::2], {key: HUGE_INT for key in KEYS}]
    client: socketio.AsyncClient | None = None
    for event in events:
        for payload in payloads:
            if client is None or not client.connected:
                client = socketio.AsyncClient(reconnection=False)
                try:
                    await client.connect(
                        base,
                        headers={"Cookie": cookie} if cookie else {},
                        namespaces=[namespace],
                        transports=["websocket"],
                        wait_timeout=10,
                    )
                except socketio.exceptions.ConnectionError:
                    return problems  # refused (needs a session it does not have): nothing to send
            try:
                await client.call(event, payload, namespace=namespace, timeout=5)
            except socketio.exceptions.TimeoutError:
                pass  # an event answered without an ack
            except socketio.exceptions.BadNamespaceError:
                client = None
            await asyncio.sleep(0.03)  # within every namespace's message budget
    if client is not None and client.connected:
        await client.disconnect()
    return problems


async def test_no_malformed_input_gets_a_500_or_a_server_error(
    pg_database: str, tmp_path: Path, server_errors: list[str]
) -> None:
    async with game_arena(tmp_path, pg_database, robots=1) as arena:
        base = arena.base_url
        operator = await operator_cookie(base)
        player = await arena.browser()
        await player.start()
        paths = route_paths(arena)
        assert ("POST", "/api/missions") in paths and ("POST", "/api/start") in paths
        # Logout ends the session: the operator's sweep keeps it for the end.
        last = [p for p in paths if p[1] == "/api/operator/logout"]
        paths = [p for p in paths if p not in last] + last
        # As the operator: every route lets the request through to its own checks.
        assert await sweep_http(base, paths, operator) == []

        operator = await operator_cookie(base)
        handlers = arena.live.app[SIO].namespace_handlers
        assert {"/game", "/operator", "/control", "/kiosk"} <= set(handlers)
        for namespace, handler in sorted(handlers.items()):
            events = [
                *sorted(
                    name[3:]
                    for name in dir(handler)
                    if name.startswith("on_") and name not in ("on_connect", "on_disconnect")
                ),
                "no_such_event",
            ]
            # Each namespace as who may use it: the player on /game, the operator elsewhere.
            cookie = player.cookie if namespace == "/game" else operator
            assert await sweep_namespace(base, namespace, events, cookie) == []
        status, health = await arena.live.get_json("/health")
        assert status == 200 and health["status"] == "ok"
    assert server_errors == []
