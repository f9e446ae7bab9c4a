"""`arena replay`'s server: a recording played onto the bus, `/state`, `/game` and `/kiosk`, the
replay page, the kiosk and a read-only player view of a recorded robot (`/play?robot=NAME`).

No cameras, robots, game loop or database: the bus and the `/state` broadcaster are the live
server's own (`bus_context`), so a page cannot tell a replayed pose from a live one.
"""

from __future__ import annotations

import time
from collections.abc import AsyncIterator, Callable
from pathlib import Path

from aiohttp import web

from arena.app.bus import bus_context
from arena.app.keys import BUS, EMITTER, SIO, STATE
from arena.app.namespaces import namespaces_service
from arena.bus import Bus
from arena.http.errors import json_errors
from arena.http.guard import body_deadline, host_check, same_origin_writes
from arena.http.replay import REPLAYER, setup_replay
from arena.http.static import setup_static
from arena.hub.engine import ArenaSocketServer
from arena.hub.engineio_compat import disconnect_all
from arena.hub.replay_views import ReplayGame, ReplayKiosk
from arena.recording import schemas
from arena.recording.playback import PlaybackClock
from arena.recording.reader import RecordingInfo
from arena.recording.replayer import Replayer
from arena.tasks import start_task, stop_tasks

REPLAY_GAME = web.AppKey("replay_game", ReplayGame)
REPLAY_KIOSK = web.AppKey("replay_kiosk", ReplayKiosk)


def video_robots(info: RecordingInfo) -> list[str]:
    """The robots whose own camera the recording holds."""
    prefix, suffix = schemas.ROBOT_CAMERA_PREFIX, "/camera"
    return sorted(
        topic[len(prefix) : -len(suffix)]
        for topic in info.topics
        if topic.startswith(prefix) and topic.endswith(suffix)
    )


def views_context(info: RecordingInfo) -> Callable[[web.Application], AsyncIterator[None]]:
    """`/game` and `/kiosk` of the replay, sent through the emitter (registered with `/state`
    by `namespaces_service`)."""

    async def views_context(app: web.Application) -> AsyncIterator[None]:
        emitter = app[EMITTER]
        game = app[REPLAY_GAME] = ReplayGame(
            app[BUS], emitter, {robot: True for robot in video_robots(info)}
        )
        kiosk = app[REPLAY_KIOSK] = ReplayKiosk(app[BUS], emitter)
        removes = [emitter.add(game), emitter.add(kiosk)]
        try:
            yield
        finally:
            for remove in removes:
                remove()

    return views_context


def replay_context(
    path: Path, info: RecordingInfo, speed: float, paused: bool
) -> Callable[[web.Application], AsyncIterator[None]]:
    """The replayer's task for the app's lifetime."""

    async def replay_context(app: web.Application) -> AsyncIterator[None]:
        duration = max(0.0, (info.end_ns - info.start_ns) / 1e9)
        clock = PlaybackClock(duration, speed, time.monotonic, paused=paused)
        replayer = app[REPLAYER] = Replayer(path, app[BUS], clock, info.start_ns, info.topics)
        task = start_task(replayer.run(), "replay")
        try:
            yield
        finally:
            await stop_tasks(task)

    return replay_context


def build_replay_app(
    path: Path,
    info: RecordingInfo,
    speed: float = 1.0,
    paused: bool = False,
    allowed_hosts: tuple[str, ...] = (),
) -> web.Application:
    """The replay server for the recording at `path` (`info`: what `recording_info` read)."""
    app = web.Application(
        client_max_size=64 * 1024,
        middlewares=[host_check(allowed_hosts), same_origin_writes, body_deadline, json_errors],
    )
    app[BUS] = Bus()
    app[SIO] = ArenaSocketServer()
    app[SIO].attach(app)
    app.on_shutdown.append(lambda app: disconnect_all(app[SIO]))
    app.cleanup_ctx.extend(
        [
            bus_context,
            views_context(info),
            namespaces_service(STATE, REPLAY_GAME, REPLAY_KIOSK).context,
            replay_context(path, info, speed, paused),
        ]
    )
    setup_replay(app, path.name, video_robots(info))
    setup_static(app, replaced=("/play",))
    return app
