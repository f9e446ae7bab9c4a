"""Cameras and the tracker as one cleanup context: camera tasks -> bus -> tracker -> POSES
(and FRAME_POSES)."""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import AsyncIterator

from aiohttp import web

from arena.app.keys import BUS, CAMERAS, CONFIG, TRACKER
from arena.app.services import Service
from arena.bus import CAMERA_FRAMES, CAMERA_POSES, CAMERA_STATS, FRAME_POSES, ODOMETRY, POSES
from arena.tasks import start_task, stop_tasks
from arena.tracking import Tracker
from arena.vision.pipeline import CameraTask

_LOGGER = logging.getLogger(__name__)

TICK_S = 0.1  # how often tracks are checked for staleness


async def cameras_context(app: web.Application) -> AsyncIterator[None]:
    """Tracker subscribed before the cameras start; cameras stopped before it goes."""
    config, bus = app[CONFIG], app[BUS]
    tracker = app[TRACKER] = Tracker(
        config,
        on_pose=lambda pose: bus.publish(POSES, pose),
        on_frame_pose=lambda pose: bus.publish(FRAME_POSES, pose),
    )
    unsubscribes = [
        bus.subscribe(CAMERA_POSES, tracker.add_camera_pose),
        bus.subscribe(ODOMETRY, tracker.add_odometry),
    ]
    recording = config.recording
    on_jpeg = (
        (lambda frame: bus.publish(CAMERA_FRAMES, frame))
        if recording is not None and recording.camera_fps > 0
        else None
    )
    cameras = app[CAMERAS] = {
        camera.name: CameraTask(
            config,
            camera,
            on_camera_pose=lambda pose: bus.publish(CAMERA_POSES, pose),
            on_stats=lambda stats: bus.publish(CAMERA_STATS, stats),
            on_jpeg=on_jpeg,
        )
        for camera in config.cameras
    }
    started: list[CameraTask] = []
    try:
        for task in cameras.values():
            await task.start()
            started.append(task)
            _LOGGER.info("camera %s: reading %s", task.camera.name, task.camera.source)
        ticker = start_task(_tick(tracker), "tracker staleness")
        try:
            yield
        finally:
            await stop_tasks(ticker)
    finally:
        for task in reversed(started):
            await task.stop()
        for unsubscribe in unsubscribes:
            unsubscribe()


async def _tick(tracker: Tracker) -> None:
    """Mark silent tracks stale at a steady pace."""
    while True:
        await asyncio.sleep(TICK_S)
        tracker.tick(time.monotonic())


CAMERAS_SERVICE = Service(
    "cameras", cameras_context, needs=(CONFIG, BUS), provides=(TRACKER, CAMERAS)
)
