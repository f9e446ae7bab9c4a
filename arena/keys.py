"""Typed aiohttp application keys for the shared services (one place, so peers agree)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import socketio
from aiohttp import web

from arena.bus import Bus
from arena.config import ArenaConfig

if TYPE_CHECKING:
    from arena.store import Store
    from arena.vision.pipeline import CameraTask

CONFIG = web.AppKey("config", ArenaConfig)
BUS = web.AppKey("bus", Bus)
SIO = web.AppKey("sio", socketio.AsyncServer)
STORE: web.AppKey[Store] = web.AppKey("store")
STARTED_AT = web.AppKey("started_at", float)
CAMERAS: web.AppKey[dict[str, CameraTask]] = web.AppKey("cameras")
