"""Every typed aiohttp application key of `arena serve`, owned by the composition root.

Only `arena/app/` (and the tests) read them: the routes and namespaces below are handed what they
use, so no layer under `app/` meets the others here.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from typing import Any

import socketio
from aiohttp import web

from arena.access.auth import OperatorAuth
from arena.access.seats import Seats
from arena.bus import Bus
from arena.config import ArenaConfig
from arena.game.loop import GameLoop
from arena.hub.broadcaster import StateNamespace
from arena.hub.control import ControlNamespace
from arena.hub.emitter import Emitter
from arena.hub.game import GameNamespace
from arena.hub.kiosk import KioskNamespace
from arena.hub.operator import OperatorNamespace
from arena.hub.relay import VideoRelay
from arena.jsonapi import BodyCaps
from arena.missions.service import MissionService
from arena.model.mission import Mission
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
STORE = web.AppKey("store", Store)
BUS = web.AppKey("bus", Bus)
EMITTER = web.AppKey("emitter", Emitter)  # every browser push but the video
TRACKER = web.AppKey("tracker", Tracker)
CAMERAS: web.AppKey[dict[str, CameraTask]] = web.AppKey("cameras")
FLOOR_MAPPER = web.AppKey("floor_mapper", FloorMapper)
ROBOTS = web.AppKey("robots", RobotFleet)
MISSIONS = web.AppKey("missions", MissionService)
RELAY = web.AppKey("relay", VideoRelay)
GAME = web.AppKey("game", GameLoop)
RECORDING = web.AppKey("recording", RecordingWriter)  # only with [recording] dir
KIOSK_BOARDS: web.AppKey[Callable[[], Awaitable[dict[str, Any]]]] = web.AppKey("kiosk_boards")
# The Socket.IO namespaces, each set by the context that owns it and registered by
# arena/app/namespaces.py.
STATE = web.AppKey("state_namespace", StateNamespace)  # /state
CONTROL = web.AppKey("control", ControlNamespace)  # /control
PLAYERS = web.AppKey("players_namespace", GameNamespace)  # /game
CONSOLE = web.AppKey("console_namespace", OperatorNamespace)  # /operator
KIOSK = web.AppKey("kiosk_namespace", KioskNamespace)  # /kiosk
