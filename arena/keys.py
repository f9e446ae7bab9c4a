"""Every typed aiohttp application key of the server, in one module so peers agree on them.

It sits just above the bus (below `hub/` and `http/`, which read these keys at request time) so the
routes can reach the services without importing the composition root in `arena/app/`. Types from
the layers above (the `/control` namespace, the video relay, the game loop) are imported for the
type checker only.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from typing import TYPE_CHECKING, Any

import socketio
from aiohttp import web

from arena.access.auth import OperatorAuth
from arena.access.seats import Seats
from arena.bus import Bus
from arena.config import ArenaConfig
from arena.jsonapi import BodyCaps
from arena.model.mission import Mission

if TYPE_CHECKING:
    from arena.game.loop import GameLoop
    from arena.hub.control import ControlNamespace
    from arena.hub.emitter import Emitter
    from arena.hub.relay import VideoRelay
    from arena.missions.service import MissionService
    from arena.recording.writer import RecordingWriter
    from arena.robots.fleet import RobotFleet
    from arena.store import Store
    from arena.tracking import Tracker
    from arena.vision.mapping import FloorMapper
    from arena.vision.pipeline import CameraTask

# Set by build_app.
CONFIG = web.AppKey("config", ArenaConfig)
STARTED_AT = web.AppKey("started_at", float)
SIO = web.AppKey("sio", socketio.AsyncServer)
MISSION = web.AppKey("mission", Mission)
OPERATOR = web.AppKey("operator", OperatorAuth)
SEATS = web.AppKey("seats", Seats)  # which browser session holds which robot
BODY_CAPS = web.AppKey("body_caps", BodyCaps)  # the largest body of each path
# Set by the cleanup contexts of arena/app/, in the order they start.
STORE: web.AppKey[Store] = web.AppKey("store")
BUS = web.AppKey("bus", Bus)
EMITTER: web.AppKey[Emitter] = web.AppKey("emitter")  # every browser push but the video
TRACKER: web.AppKey[Tracker] = web.AppKey("tracker")
CAMERAS: web.AppKey[dict[str, CameraTask]] = web.AppKey("cameras")
FLOOR_MAPPER: web.AppKey[FloorMapper] = web.AppKey("floor_mapper")
ROBOTS: web.AppKey[RobotFleet] = web.AppKey("robots")
CONTROL: web.AppKey[ControlNamespace] = web.AppKey("control")
MISSIONS: web.AppKey[MissionService] = web.AppKey("missions")
RELAY: web.AppKey[VideoRelay] = web.AppKey("relay")
GAME: web.AppKey[GameLoop] = web.AppKey("game")
RECORDING: web.AppKey[RecordingWriter] = web.AppKey("recording")  # only with [recording] dir
KIOSK_BOARDS: web.AppKey[Callable[[], Awaitable[dict[str, Any]]]] = web.AppKey("kiosk_boards")
