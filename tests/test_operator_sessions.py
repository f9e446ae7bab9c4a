"""An operator session that ends takes its Socket.IO connections with it, on every namespace:
logout, a new login from the same browser, and the session's time running out. Real game server,
the relay watching r1's real (simulated IP Webcam) camera."""

from __future__ import annotations

from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest
import socketio
from aiohttp import ClientSession, CookieJar

from arena.access.auth import COOKIE_NAME
from arena.app.keys import OPERATOR, RELAY, SIO
from tests.game_server_kit import GameArena, game_arena
from tests.operator_kit import PASSWORD, operator_cookie
from tests.polling import eventually

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]

NAMESPACES = ["/operator", "/state", "/control"]


@pytest.fixture
async def arena(pg_database: str, tmp_path: Path) -> AsyncIterator[GameArena]:
    async with game_arena(tmp_path, pg_database, robots=2, robot_camera=True) as arena:
        yield arena


class Console:
    """A Socket.IO connection with an operator cookie on NAMESPACES, counting what it gets."""

    def __init__(self) -> None:
        self.client = socketio.AsyncClient(reconnection=False)
        self.pushes = 0
        self.gone: set[str] = set()
        for namespace in NAMESPACES:
            self.client.on("*", self._push, namespace=namespace)
            self.client.on(
                "disconnect", lambda *a, ns=namespace: self.gone.add(ns), namespace=namespace
            )

    async def _push(self, event: str, *data: Any) -> None:
        self.pushes += 1

    @classmethod
    async def open(cls, arena: GameArena, cookie: str) -> Console:
        console = cls()
        await console.client.connect(
            arena.base_url,
            headers={"Cookie": cookie},
            namespaces=NAMESPACES,
            transports=["websocket"],
            wait_timeout=10,
        )
        return console

    async def watch(self, robot: str) -> None:
        answer = await self.client.call("watch", {"robot": robot}, namespace="/operator", timeout=5)
        assert answer == {"ok": True}


def viewers(arena: GameArena) -> int:
    return arena.live.app[RELAY].stats()["r1"]["viewers"]


def operator_sids(arena: GameArena) -> list[str]:
    return [sid for sid, _ in arena.live.app[SIO].manager.get_participants("/operator", None)]


async def test_logout_closes_the_sessions_sockets_and_stops_its_video(arena: GameArena) -> None:
    cookie = await operator_cookie(arena.base_url)
    other = await Console.open(arena, await operator_cookie(arena.base_url))  # another laptop
    consoles = [await Console.open(arena, cookie) for _ in range(2)]
    await consoles[0].watch("r1")
    await eventually(lambda: viewers(arena) == 1, timeout_s=10)
    await eventually(lambda: consoles[0].pushes > 3, timeout_s=10)

    async with (
        ClientSession(headers={"Cookie": cookie}) as http,
        http.post(f"{arena.base_url}/api/operator/logout") as r,
    ):
        assert r.status == 200
    for console in consoles:
        await eventually(lambda c=console: c.gone == set(NAMESPACES), timeout_s=10)
    assert viewers(arena) == 0  # the watch ended with its connection
    assert operator_sids(arena) == [other.client.get_sid("/operator")]
    # The other session is untouched and still served.
    pushes = other.pushes
    await eventually(lambda: other.pushes > pushes, timeout_s=10)
    assert other.gone == set()
    await other.client.disconnect()


async def test_a_new_login_from_the_same_browser_ends_the_old_sessions_sockets(
    arena: GameArena,
) -> None:
    # One browser: it sends its cookie with the new login.
    async with ClientSession(cookie_jar=CookieJar(unsafe=True)) as http:
        async with http.post(
            f"{arena.base_url}/api/operator/login", json={"password": PASSWORD}
        ) as r:
            assert r.status == 200
            first = f"{COOKIE_NAME}={r.cookies[COOKIE_NAME].value}"
        console = await Console.open(arena, first)
        await console.watch("r1")
        await eventually(lambda: viewers(arena) == 1, timeout_s=10)
        async with http.post(
            f"{arena.base_url}/api/operator/login", json={"password": PASSWORD}
        ) as r:
            assert r.status == 200
            second = f"{COOKIE_NAME}={r.cookies[COOKIE_NAME].value}"
    assert second != first
    await eventually(lambda: console.gone == set(NAMESPACES), timeout_s=10)
    assert viewers(arena) == 0
    fresh = await Console.open(arena, second)
    assert fresh.client.connected
    await fresh.client.disconnect()


async def test_a_session_whose_time_is_up_closes_its_sockets(arena: GameArena) -> None:
    arena.live.app[OPERATOR].max_age_s = 4.0  # time enough to connect on a busy machine
    console = await Console.open(arena, await operator_cookie(arena.base_url))
    await console.watch("r1")
    await eventually(lambda: viewers(arena) == 1, timeout_s=10)
    await eventually(lambda: console.gone == set(NAMESPACES), timeout_s=15)
    assert viewers(arena) == 0
    assert operator_sids(arena) == []
