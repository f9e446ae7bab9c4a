"""A live game server for tests: the real app with a [game], its overhead camera an MJPEG stream of
a synthetic scene, simulated TCP robots, and browsers as aiohttp sessions + Socket.IO clients."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import socketio
from aiohttp import ClientSession, CookieJar, TCPConnector

from arena.sim.ipwebcam.server import IpWebcamSim
from arena.sim.overhead.scenario import benchmark_spec
from arena.sim.overhead.scene import SceneRenderer
from arena_robot_clients.sim.robot import SimRobot
from tests.live_kit import LiveArena, arena_server
from tests.polling import eventually

# The benchmark scene's first robots stand at (-0.9, -0.45) and (-0.3, -0.45).
BOUNDS = {"x_min": -1.5, "y_min": -1.0, "x_max": 1.5, "y_max": 1.0}


@dataclass
class GameArena:
    """The live server, its camera and robots."""

    live: LiveArena
    camera: IpWebcamSim
    robots: dict[str, SimRobot]
    robot_camera: IpWebcamSim | None = None  # r1's own camera, with `robot_camera`
    browsers: list[Browser] = field(default_factory=list)

    @property
    def base_url(self) -> str:
        """The server's address, `http://127.0.0.1:<port>`."""
        return self.live.url("")

    async def browser(self, address: str | None = None) -> Browser:
        """A new browser (its own cookie jar), connecting from `address` (a loopback address
        such as 127.0.0.2: a client machine of its own); closed with the arena."""
        browser = Browser(self.base_url, address)
        self.browsers.append(browser)
        return browser

    async def game(self) -> dict[str, Any]:
        """`GET /api/game`."""
        status, body = await self.live.get_json("/api/game")
        assert status == 200, body
        return body

    async def wait_game(self, until: Any, timeout_s: float = 20.0) -> dict[str, Any]:
        """Poll `GET /api/game` until `until(body)`."""
        return await self.live.poll("/api/game", until, timeout_s)


class Browser:
    """One browser: a cookie jar for the REST API and Socket.IO clients that send its cookie."""

    def __init__(self, base_url: str, address: str | None = None) -> None:
        self.base_url = base_url
        self.address = address
        self.http = ClientSession(cookie_jar=CookieJar(unsafe=True), connector=self._connector())
        self.clients: list[socketio.AsyncClient] = []
        self._sessions: list[ClientSession] = []
        self.received: dict[str, list[Any]] = {}

    def _connector(self) -> TCPConnector:
        """Connections from this browser's address (any loopback address: the default)."""
        return TCPConnector(local_addr=(self.address, 0) if self.address else None)

    @property
    def cookie(self) -> str:
        return "; ".join(f"{c.key}={c.value}" for c in self.http.cookie_jar)

    async def post(self, path: str, body: Any = None) -> tuple[int, Any]:
        async with self.http.post(f"{self.base_url}{path}", json=body or {}) as response:
            return response.status, await response.json(content_type=None)

    async def get(self, path: str) -> tuple[int, Any]:
        async with self.http.get(f"{self.base_url}{path}") as response:
            return response.status, await response.json(content_type=None)

    async def start(self) -> dict[str, Any]:
        """Press Start; the robot it got."""
        status, body = await self.post("/api/start")
        assert status == 200, body
        return body

    async def connect(
        self, namespace: str = "/game", cookie: str | None = None, auth: Any = None
    ) -> socketio.AsyncClient:
        """A Socket.IO client on `namespace` with this browser's cookie (or `cookie`) and the
        connect's `auth`; every message it receives is kept in `received[event]` (a tuple when
        it has several parts)."""
        session = ClientSession(connector=self._connector())
        self._sessions.append(session)
        client = socketio.AsyncClient(reconnection=False, http_session=session)

        @client.on("*", namespace=namespace)
        async def any_event(event: str, *data: Any) -> None:
            self.received.setdefault(event, []).append(data[0] if len(data) == 1 else data or None)

        await client.connect(
            self.base_url,
            headers={"Cookie": self.cookie if cookie is None else cookie},
            namespaces=[namespace],
            transports=["websocket"],
            wait_timeout=10,  # python-socketio's 1 s is missed by a busy machine's server
            auth=auth,
        )
        self.clients.append(client)
        return client

    async def wait(self, event: str, until: Any = bool, timeout_s: float = 10.0) -> Any:
        """The first message of `event` for which `until(message)` holds."""

        def found() -> Any:
            return next((m for m in self.received.get(event, ()) if until(m)), None)

        return await eventually(found, timeout_s, 0.02)

    def events(self, kind: str) -> list[dict[str, Any]]:
        """Game events of one type received on `/game` so far."""
        return [e for batch in self.received.get("events", ()) for e in batch if e["type"] == kind]

    async def close(self) -> None:
        for client in self.clients:
            if client.connected:
                await client.disconnect()
        for session in self._sessions:
            await session.close()
        await self.http.close()


@contextlib.asynccontextmanager
async def game_arena(
    tmp_path: Path,
    database_url: str,
    robots: int = 2,
    *,
    lives: int = 3,
    countdown_s: float = 30.0,
    frozen_out_s: float = 30.0,
    robot_camera: bool = False,
    game: Mapping[str, Any] | None = None,
) -> AsyncIterator[GameArena]:
    """Standing robots seen by the overhead camera, each robot's simulator connected over TCP
    (with `robot_camera`, r1 has its own camera: an IP Webcam simulator of small JPEGs; `game`:
    more keys of [game]); yields once every robot is free (link up and tracked)."""
    renderer = SceneRenderer(benchmark_spec(robots=robots, standing=robots))
    camera = IpWebcamSim([renderer.encode(renderer.render(0.0))], fps=15)
    await camera.start()
    own = None
    if robot_camera:
        own = IpWebcamSim([_jpeg(shade) for shade in ROBOT_CAMERA_SHADES], fps=15)
        await own.start()
    kit = {
        "bounds_m": BOUNDS,
        "countdown_s": countdown_s,
        "lives": lives,
        "frozen_out_s": frozen_out_s,
    }
    sims: dict[str, SimRobot] = {}
    arena: GameArena | None = None
    try:
        async with arena_server(
            tmp_path,
            database_url,
            renderer,
            f"{camera.url}/video",
            ports=robots + 1,
            tables={"game": {**kit, **(game or {})}},
            robot_cameras={"r1": f"{own.url}/video"} if own is not None else None,
        ) as live:
            for robot in renderer.spec.robots:
                sims[robot.name] = SimRobot(
                    robot.name, "127.0.0.1", live.main_port, keep_commands=True
                )
                sims[robot.name].start()
            arena = GameArena(live, camera, sims, own)
            try:
                await live.poll(
                    "/api/robots",
                    lambda b: all(
                        r["pose"] and not r["pose"]["stale"] and (r["link"] or {}).get("connected")
                        for r in b["robots"]
                    ),
                    timeout_s=30.0,
                )
                yield arena
            finally:
                await asyncio.gather(*(sim.close() for sim in sims.values()))
    finally:
        # After the server stopped: its browsers see it go (a game ended by the shutdown).
        for browser in arena.browsers if arena is not None else ():
            await browser.close()
        await camera.stop()
        if own is not None:
            await own.stop()


ROBOT_CAMERA_SHADES = (60, 120, 180)  # the grey levels of r1's camera frames, in turn


def _jpeg(shade: int) -> bytes:
    """A 640x480 grey JPEG (a robot camera's frame)."""
    ok, data = cv2.imencode(".jpg", np.full((480, 640, 3), shade, dtype=np.uint8))
    assert ok
    return data.tobytes()
