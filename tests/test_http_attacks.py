"""Attacks on the real HTTP and Socket.IO server: the operator session, DNS rebinding, cross-site
writes, agent tokens, static files. After each, the server still serves everyone else."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
import socketio
from aiohttp import ClientSession, CookieJar

from tests.http_kit import Served, served_config, serving
from tests.operator_kit import PASSWORD, operator_cookie
from tests.robots_kit import robot_table


@pytest.fixture
async def served(pg_database: str, tmp_path: Path):
    """The whole app with the operator password set; r1 has an agent token."""
    config = served_config(
        tmp_path,
        robots=[robot_table("r1", 20, agent_token="agent-1"), robot_table("r2", 21)],
        server={"allowed_hosts": ["arena.example", ".lan.example"]},
    )
    async with serving(config, pg_database) as server:
        yield server


def browser_like() -> ClientSession:
    """An HTTP client that keeps cookies from 127.0.0.1, as a browser does."""
    return ClientSession(cookie_jar=CookieJar(unsafe=True))


async def still_serving(server: Served) -> None:
    """/health answers and the database is up."""
    async with ClientSession() as http, http.get(f"{server.url}/health") as response:
        assert response.status == 200
        assert (await response.json())["database"] == "ok"


async def test_operator_login_is_rate_limited_and_logout_ends_the_session(
    served: Served, caplog
) -> None:
    caplog.set_level(logging.DEBUG)
    url = served.url
    async with browser_like() as http:
        async with http.get(f"{url}/api/operator/session") as r:
            assert await r.json() == {"enabled": True, "operator": False}
        async with http.get(f"{url}/operator") as r:
            page = await r.text()
        assert 'type="password"' in page and PASSWORD not in page
        # Refused shapes first: these are not password attempts.
        async with http.post(f"{url}/api/operator/login", data=b"password=x") as r:
            assert r.status == 415
        async with http.post(f"{url}/api/operator/login", json={"pw": 1}) as r:
            assert r.status == 400
        for attempt in range(5):
            async with http.post(
                f"{url}/api/operator/login", json={"password": f"no{attempt}"}
            ) as r:
                assert r.status == 401 and (await r.json())["error"] == "wrong password"
        # The sixth try within the minute waits, even with the right password.
        async with http.post(f"{url}/api/operator/login", json={"password": PASSWORD}) as r:
            assert r.status == 429 and int(r.headers["Retry-After"]) > 0
    # Another address is not held up by that (each address has its own budget).
    cookie = await operator_cookie_from(url, "127.0.0.3")
    assert "HttpOnly" in cookie.header and "SameSite=Strict" in cookie.header
    async with ClientSession(headers={"Cookie": cookie.value}) as http:
        async with http.get(f"{url}/api/operator/session") as r:
            assert (await r.json())["operator"] is True
        async with http.post(f"{url}/api/cameras/nope/refresh") as r:
            assert r.status == 404  # past the operator check: there is no such camera
        async with http.post(f"{url}/api/operator/logout") as r:
            assert await r.json() == {"operator": False}
    # The cookie of a finished session is worth nothing, even replayed by hand.
    async with ClientSession(headers={"Cookie": cookie.value}) as http:
        async with http.get(f"{url}/api/operator/session") as r:
            assert (await r.json())["operator"] is False
        async with http.post(f"{url}/api/cameras/nope/refresh") as r:
            assert r.status == 403
    assert PASSWORD not in caplog.text
    await still_serving(served)


class Cookie:
    """A Set-Cookie header and the Cookie value to send back."""

    def __init__(self, header: str) -> None:
        """Parse `name=value; attributes`."""
        self.header = header
        self.value = header.split(";", 1)[0]


async def operator_cookie_from(url: str, address: str) -> Cookie:
    """Log in from the loopback `address` (a second host) and return the session cookie."""
    import aiohttp

    connector = aiohttp.TCPConnector(local_addr=(address, 0))
    async with (
        ClientSession(connector=connector) as http,
        http.post(f"{url}/api/operator/login", json={"password": PASSWORD}) as r,
    ):
        assert r.status == 200, await r.text()
        return Cookie(r.headers["Set-Cookie"])


async def test_without_a_password_nothing_operator_only_is_reachable(
    pg_database: str, tmp_path: Path
) -> None:
    config = served_config(tmp_path, password=None)
    async with serving(config, pg_database) as server, browser_like() as http:
        async with http.get(f"{server.url}/api/operator/session") as r:
            state = await r.json()
        assert state["enabled"] is False and "ARENA_OPERATOR_PASSWORD" in state["help"]
        for password in ("", "x" * 8, "None", "null"):
            async with http.post(
                f"{server.url}/api/operator/login", json={"password": password}
            ) as r:
                assert r.status in (400, 403)
        async with http.post(f"{server.url}/api/cameras/top/refresh") as r:
            assert r.status == 403 and "ARENA_OPERATOR_PASSWORD" in (await r.json())["error"]
        async with http.get(f"{server.url}/operator") as r:
            assert "ARENA_OPERATOR_PASSWORD" in await r.text()


async def test_dns_rebinding_names_are_refused_for_http_and_socketio(served: Served) -> None:
    url = served.url
    evil = {"Host": f"attacker.example:{served.port}", "Origin": "http://attacker.example"}
    async with ClientSession() as http:
        for path in ("/api/robots", "/health", "/", "/socket.io/?EIO=4&transport=polling"):
            async with http.get(f"{url}{path}", headers=evil) as r:
                assert r.status == 400, path
                assert "attacker.example" in (await r.json())["error"]
        # The names the server answers to: its address, localhost, allowed_hosts.
        for host in ("127.0.0.1", "localhost", "arena.example", "robots.lan.example", "[::1]"):
            async with http.get(f"{url}/api/robots", headers={"Host": f"{host}:8080"}) as r:
                assert r.status == 200, host
        async with http.get(f"{url}/api/robots", headers={"Host": "lan.example.evil"}) as r:
            assert r.status == 400
    client = socketio.AsyncClient(reconnection=False)
    with pytest.raises(socketio.exceptions.ConnectionError):
        await client.connect(url, namespaces=["/control"], transports=["websocket"], headers=evil)
    # A browser on the real name still connects.
    client = socketio.AsyncClient(reconnection=False)
    await client.connect(url, namespaces=["/control"], transports=["websocket"])
    ack = await client.call("emergency_stop", namespace="/control", timeout=2)
    assert ack["ok"] is False and "seated players" in ack["error"]  # answered: it got through
    ack = await client.call("resume", namespace="/control", timeout=2)
    assert ack["ok"] is False and "operator" in ack["error"]
    await client.disconnect()
    await still_serving(served)


async def test_cross_site_writes_are_refused_even_with_an_operator_cookie(served: Served) -> None:
    url = served.url
    cookie = await operator_cookie(url)
    async with ClientSession(headers={"Cookie": cookie}) as http:
        refresh = f"{url}/api/cameras/nope/refresh"
        async with http.post(refresh, headers={"Origin": "http://attacker.example"}) as r:
            assert r.status == 403 and "cross-site" in (await r.json())["error"]
        for content_type in (
            "application/x-www-form-urlencoded",
            "multipart/form-data; boundary=x",
            "text/plain",
        ):
            async with http.post(refresh, data=b"a=1", headers={"Content-Type": content_type}) as r:
                assert r.status == 415, content_type
        async with http.post(refresh, headers={"Origin": url}) as r:
            assert r.status == 404  # same origin, no body: on to the route
        async with http.put(
            f"{url}/agentReady/2", json={"ready": 1}, headers={"Origin": "http://attacker.example"}
        ) as r:
            assert r.status == 403
        async with http.get(f"{url}/agentGo/1") as r:
            assert await r.json() == {"ready": 0}


async def test_agent_ready_needs_the_agent_token_or_the_operator(served: Served) -> None:
    url = served.url
    async with ClientSession() as http:
        async with http.put(f"{url}/agentReady/1", json={"ready": 1}) as r:
            assert r.status == 403 and "agent_token" in (await r.json())["error"]
        async with http.put(
            f"{url}/agentReady/1", json={"ready": 1}, headers={"X-Agent-Token": "wrong"}
        ) as r:
            assert r.status == 403
        async with http.put(f"{url}/agentsLocal/1", json={"position": [0, 0, 0]}) as r:
            assert r.status == 403
        async with http.put(
            f"{url}/agentReady/1", json={"ready": 1}, headers={"X-Agent-Token": "agent-1"}
        ) as r:
            assert r.status == 200
        async with http.put(f"{url}/agentReady/1?token=agent-1", json={"ready": 0}) as r:
            assert r.status == 200
        async with http.put(f"{url}/agentReady/2", json={"ready": 1}) as r:
            assert r.status == 200  # r2 has no agent_token: open, as documented
    cookie = await operator_cookie(url)
    async with ClientSession(headers={"Cookie": cookie}) as http:
        async with http.put(f"{url}/agentReady/1", json={"ready": 1}) as r:
            assert r.status == 200
        async with http.get(f"{url}/agentGo/1") as r:
            assert await r.json() == {"ready": 1}


async def test_static_serves_the_pages_files_and_nothing_else(served: Served) -> None:
    async with ClientSession() as http:
        for path in (
            "/static/home/home.js",
            "/static/shared/phone.css",
            "/static/operator/operator.js",
        ):
            async with http.get(f"{served.url}{path}") as r:
                assert r.status == 200, path
        for path in (
            "/static/package.json",
            "/static/package-lock.json",
            "/static/node_modules/three/package.json",
            "/static/node_modules/three/build/three.module.js",
            "/static/test/stats.test.js",
            "/static/eslint.config.js",
            "/static/tsconfig.json",
            "/static/.gitignore",
            "/static/play/../package.json",
            "/static/%2e%2e/pyproject.toml",
        ):
            async with http.get(f"{served.url}{path}") as r:
                assert r.status == 404, path
        async with http.get(f"{served.url}/vendor/three/build/three.module.js") as r:
            assert r.status == 200  # the vendored modules the pages import
