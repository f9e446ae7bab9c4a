"""The recorder as a cleanup context: MCAP files of poses, drive commands and the game."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator

from aiohttp import web

from arena.app.services import Service
from arena.keys import BUS, CONFIG, RECORDING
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
    )
    writer = app[RECORDING] = RecordingWriter(settings.directory(config.server.data_dir), limits)
    await asyncio.to_thread(writer.start)
    unsubscribe = Recorder(app[BUS], writer, 1.0 / settings.snapshot_hz).start()
    _LOGGER.info("recording into %s", writer.directory)
    try:
        yield
    finally:
        unsubscribe()
        await asyncio.to_thread(writer.stop)
        _LOGGER.info(
            "recording stopped: %d messages written, %d dropped", writer.written, writer.dropped
        )


RECORDING_SERVICE = Service("recording", recording_context, needs=(CONFIG, BUS))
