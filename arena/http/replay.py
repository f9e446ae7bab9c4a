"""The replay's page and controls: `/replay`, `GET /api/replay`, `POST /api/replay`."""

from __future__ import annotations

import dataclasses

from aiohttp import web

from arena.http.static import WEB_DIR, html_page
from arena.jsonapi import json_error, read_json_object
from arena.model.numbers import NumberError, finite_number
from arena.recording.playback import SPEEDS
from arena.recording.replayer import Replayer

REPLAYER = web.AppKey("replayer", Replayer)
FILE_NAME = web.AppKey("replay_file", str)
VIDEO_ROBOTS = web.AppKey("replay_video_robots", list)
MAX_CONTROL_BYTES = 1024


def _state(app: web.Application) -> dict[str, object]:
    replayer = app[REPLAYER]
    state = dataclasses.asdict(replayer.clock.state())
    return {
        "file": app[FILE_NAME],
        **state,
        "speeds": list(SPEEDS),
        "published": replayer.published,
        "frames": replayer.frames,
        "video_robots": app[VIDEO_ROBOTS],
    }


async def replay_state(request: web.Request) -> web.Response:
    """Where the replay is: `file`, `position_s`, `duration_s`, `speed`, `paused`."""
    return web.json_response(_state(request.app))


async def replay_control(request: web.Request) -> web.Response:
    """`{"speed"?: 0.25..4, "paused"?: bool, "seek_s"?: s}`: the new state."""
    body = await read_json_object(request, MAX_CONTROL_BYTES, web.HTTPBadRequest)
    unknown = set(body) - {"speed", "paused", "seek_s"}
    if unknown:
        raise json_error(web.HTTPBadRequest, f"unknown field {sorted(unknown)[0]!r}")
    speed = body.get("speed")
    if speed is not None and (isinstance(speed, bool) or speed not in SPEEDS):
        raise json_error(web.HTTPBadRequest, f"speed must be one of {list(SPEEDS)}")
    paused = body.get("paused")
    if paused is not None and not isinstance(paused, bool):
        raise json_error(web.HTTPBadRequest, "paused must be true or false")
    seek = body.get("seek_s")
    if seek is not None:
        try:
            seek = finite_number(seek, 1e7)
        except NumberError:
            raise json_error(web.HTTPBadRequest, "seek_s must be a number of seconds") from None
    request.app[REPLAYER].control(
        speed=None if speed is None else float(speed), paused=paused, seek_s=seek
    )
    return web.json_response(_state(request.app))


async def replay_page(request: web.Request) -> web.Response:
    """The replay console (web/replay/index.html)."""
    return await html_page(WEB_DIR / "replay" / "index.html")


async def watch_page(request: web.Request) -> web.Response:
    """`/play?robot=NAME`: the player view of a recorded robot, read-only (web/replay/watch.html)."""
    return await html_page(WEB_DIR / "replay" / "watch.html")


def setup_replay(app: web.Application, file_name: str, video_robots: list[str]) -> None:
    """Register the replay's routes; `/` leads to its page."""
    app[FILE_NAME] = file_name
    app[VIDEO_ROBOTS] = video_robots
    app.router.add_get("/replay", replay_page)
    app.router.add_get("/play", watch_page)
    app.router.add_get("/api/replay", replay_state)
    app.router.add_post("/api/replay", replay_control)
