"""The recorder as a cleanup context: MCAP files of poses, drive commands, the game and (with
`camera_fps`) the cameras' JPEG frames."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator

from aiohttp import web

from arena.app.keys import BUS, CONFIG, RECORDING
from arena.app.services import Service
from arena.recording.recorder import Recorder
from arena.recording.writer import RecordingLimits, RecordingWriter

_LOGGER = logging.getLogger(__name__)

MB = 2**20


async def recording_context(app: web.Application) -> AsyncIterator[None]:
    """Record from the bus while the app runs; the file is finished (its summary written) on stop."""
    config = app[CONFIG]
    settings = config.recording
    if settings is None:
        yield
        return
    limits = RecordingLimits(
        max_file_bytes=int(settings.max_file_mb * MB),
        max_file_s=settings.max_file_minutes * 60.0,
        max_total_bytes=int(settings.max_total_mb * MB),
        max_age_s=settings.max_age_days * 86400.0,
        queue_bytes=int(settings.queue_mb * MB),
    )
    writer = app[RECORDING] = RecordingWriter(settings.directory(config.server.data_dir), limits)
    await asyncio.to_thread(writer.start)
    recorder = Recorder(
        app[BUS], writer, 1.0 / settings.snapshot_hz, camera_fps=settings.camera_fps
    )
    unsubscribe = recorder.start()
    _LOGGER.info("recording into %s", writer.directory)
    try:
        yield
    finally:
        unsubscribe()
        await asyncio.to_thread(writer.stop)
        _LOGGER.info(
            "recording stopped: %d messages written, %d dropped (%d of them camera frames)",
            writer.written, writer.dropped, writer.dropped_frames,
        )  # fmt: skip


RECORDING_SERVICE = Service("recording", recording_context, needs=(CONFIG, BUS))
