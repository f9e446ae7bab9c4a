"""The operator's recordings: `GET /api/recordings` (the list) and `GET /api/recordings/{name}`."""

from __future__ import annotations

import asyncio
import functools
import re
from collections.abc import Callable

from aiohttp import web

from arena.access.auth import OperatorAuth
from arena.jsonapi import json_error
from arena.recording.writer import RecordingWriter, list_recordings

# Only names the writer makes: nothing a request sends can name another file.
NAME = re.compile(r"arena-\d{8}T\d{6}Z(-\d{1,3})?\.mcap")


async def recordings(
    auth: OperatorAuth, recorder: Callable[[], RecordingWriter | None], request: web.Request
) -> web.Response:
    """The recordings on disk, newest first, and what the recorder is doing."""
    await auth.require(request)
    writer = recorder()
    if writer is None:
        return web.json_response({"recording": False, "files": []})
    files = await asyncio.to_thread(list_recordings, writer.directory)
    return web.json_response(
        {
            "recording": True,
            "current": writer.current,
            "written": writer.written,
            "dropped": writer.dropped,
            "dropped_frames": writer.dropped_frames,
            "files": [
                {"name": f.name, "size": f.size, "modified": f.modified} for f in reversed(files)
            ],
        }
    )


async def download(
    auth: OperatorAuth, recorder: Callable[[], RecordingWriter | None], request: web.Request
) -> web.StreamResponse:
    """One recording as a file (the one being written reads up to its last flushed chunk)."""
    await auth.require(request)
    writer = recorder()
    name = request.match_info["name"]
    if writer is None or not NAME.fullmatch(name):
        raise json_error(web.HTTPNotFound, "no such recording")
    path = writer.directory / name
    if not await asyncio.to_thread(path.is_file):
        raise json_error(web.HTTPNotFound, "no such recording")
    return web.FileResponse(
        path,
        headers={
            "Content-Type": "application/octet-stream",
            "Content-Disposition": f'attachment; filename="{name}"',
        },
    )


def setup_recordings(
    app: web.Application, auth: OperatorAuth, recorder: Callable[[], RecordingWriter | None]
) -> None:
    """Register the routes (operator only; without `[recording]` the list is empty).
    `recorder()` is the recording context's writer (None without `[recording] dir`)."""
    app.router.add_get("/api/recordings", functools.partial(recordings, auth, recorder))
    app.router.add_get("/api/recordings/{name}", functools.partial(download, auth, recorder))
