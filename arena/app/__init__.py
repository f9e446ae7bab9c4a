"""The composition root: `build_app` makes the whole server, one cleanup context per service.

The contexts start in the order listed and stop in reverse; each declares the keys it needs and
sets (arena/app/services.py), checked when the app is built. Every key is in `arena/app/keys.py`.
"""

from __future__ import annotations

import time

from aiohttp import web
from aiohttp.typedefs import Middleware

from arena.access.auth import COOKIE_KEY_FILE, cookie_key, setup_operator_sessions
from arena.access.seats import SeatRules, Seats
from arena.app.bus import BUS_PUSH
from arena.app.cameras import CAMERAS_SERVICE
from arena.app.floor_map import FLOOR_MAP_SERVICE
from arena.app.game import GAME_SERVICE, end_game_for_shutdown
from arena.app.keys import (
    BODY_CAPS,
    BUS,
    CAMERAS,
    CONFIG,
    CONSOLE,
    CONTROL,
    FLOOR_MAPPER,
    KIOSK,
    MISSION,
    MISSIONS,
    OPERATOR,
    PLAYERS,
    RECORDING,
    SEATS,
    SIO,
    STARTED_AT,
    STATE,
    STORE,
)
from arena.app.memory import MEMORY
from arena.app.missions import missions_service
from arena.app.namespaces import namespaces_service
from arena.app.recording import RECORDING_SERVICE
from arena.app.relay import RELAY_SERVICE
from arena.app.robots import ROBOTS_SERVICE
from arena.app.services import checked_contexts
from arena.app.sessions import SESSION_SOCKETS
from arena.app.spectators import SPECTATORS
from arena.app.store import store_service
from arena.bus import Bus
from arena.config import ArenaConfig
from arena.http.boards import BoardRoutes, setup_boards
from arena.http.errors import json_errors
from arena.http.exports import setup_exports
from arena.http.floor_map import FloorMapRoutes, setup_floor_map
from arena.http.guard import (
    MAX_BODY_BYTES,
    body_deadline,
    declared_size_cap,
    host_check,
    same_origin_writes,
)
from arena.http.health import setup_health
from arena.http.join import setup_join
from arena.http.micro import MicroApi, mission_of, setup_micro_api
from arena.http.operator import setup_operator
from arena.http.play import PlayRoutes, setup_play
from arena.http.recordings import setup_recordings
from arena.http.scores import setup_scores
from arena.http.state import StateRoutes, setup_state
from arena.http.static import setup_static
from arena.hub.engine import MAX_MESSAGE_BYTES, ArenaSocketServer
from arena.hub.engineio_compat import disconnect_all
from arena.hub.spectators import ArenaRedisManager
from arena.jsonapi import BodyCaps
from arena.missions.files import MissionPlan
from arena.missions.routes import MISSION_UPLOAD, MissionRoutes, setup_mission_routes


def body_caps(config: ArenaConfig) -> BodyCaps:
    """Every route's body cap, decided here once: the guard refuses by it, the route reads by it."""
    return BodyCaps(
        MAX_BODY_BYTES,
        {"/socket.io/": MAX_MESSAGE_BYTES, MISSION_UPLOAD: config.missions.max_file_bytes},
    )


def build_app(
    config: ArenaConfig, database_url: str | None = None, mission: MissionPlan | None = None
) -> web.Application:
    """The whole server for `config`; services start and stop with the app's cleanup contexts."""
    caps = body_caps(config)
    middlewares: list[Middleware] = [
        declared_size_cap(caps),
        host_check(config.server.allowed_hosts),
        same_origin_writes,
        body_deadline,
        json_errors,
    ]
    app = web.Application(client_max_size=MAX_BODY_BYTES, middlewares=middlewares)
    app[CONFIG] = config
    app[BODY_CAPS] = caps
    app[STARTED_AT] = time.monotonic()
    app[OPERATOR] = setup_operator_sessions(
        app,
        config.operator.password,
        secure=config.server.scheme == "https",
        key=cookie_key(config.server.data_dir / COOKIE_KEY_FILE),
    )
    app[SEATS] = Seats(rules=SeatRules.of(config.game))
    bus = app[BUS] = Bus()  # bus_context delivers its topics to the browsers while the app runs
    agents = app[MISSION] = mission_of(config)  # the microcontrollers' path mission
    # The default origin check (same origin only) stays on: `[]` would switch it off and let any
    # web page a visitor has open drive the robots over a cross-site websocket.
    redis_url = config.hub.redis_url
    # With spectator processes, emits go through python-socketio's Redis manager (the public
    # broadcasts also to Redis); without, through its default in-process one.
    silent_s = config.hub.silent_client_s
    app[SIO] = (
        ArenaSocketServer(silent_s, client_manager=ArenaRedisManager(redis_url))
        if redis_url
        else ArenaSocketServer(silent_s)
    )
    app[SIO].attach(app)
    # End a running game (its players told), then close every browser connection, so shutdown
    # never waits on an open websocket.
    app.on_shutdown.append(end_game_for_shutdown)
    app.on_shutdown.append(lambda app: disconnect_all(app[SIO]))

    # In start order (each context's declared needs are checked against it here, before anything
    # starts); they stop in reverse.
    services = [
        SESSION_SOCKETS,
        store_service(database_url),
        BUS_PUSH,
        RECORDING_SERVICE,  # right after the bus: it stops after every publisher
        CAMERAS_SERVICE,
        FLOOR_MAP_SERVICE,
        ROBOTS_SERVICE,
        missions_service(mission),
        RELAY_SERVICE,
        GAME_SERVICE,
        namespaces_service(STATE, CONTROL, PLAYERS, CONSOLE, KIOSK),  # all of them, in one place
        SPECTATORS,
        MEMORY,  # last: freezes what the others built
    ]
    app.cleanup_ctx.extend(checked_contexts(app, services))
    setup_micro_api(app, MicroApi(config, bus, agents, app[OPERATOR]))
    setup_operator(app, app[OPERATOR])
    setup_health(app, app[STARTED_AT], lambda: app.get(STORE))
    setup_scores(app, lambda: app[STORE])  # the store is opened by its context before serving
    setup_exports(app, app[OPERATOR], lambda: app[STORE])
    setup_recordings(app, app[OPERATOR], lambda: app.get(RECORDING))
    setup_boards(app, BoardRoutes(lambda: app[STORE], app[OPERATOR], bus))
    setup_join(app, config.server)
    setup_mission_routes(app, MissionRoutes(lambda: app[MISSIONS], app[OPERATOR], caps))
    setup_play(
        app, PlayRoutes(config, bus, app[SEATS], lambda: app[STORE], config.game is not None)
    )
    setup_state(app, StateRoutes(config, bus, lambda: app.get(CAMERAS, {}), agents, app[OPERATOR]))
    setup_floor_map(app, FloorMapRoutes(lambda: app.get(FLOOR_MAPPER), app[OPERATOR]))
    for setup_routes in (setup_static,):
        setup_routes(app)
    return app
