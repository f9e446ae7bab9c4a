"""The operator's exports: `GET /api/games.csv`, every stored game as CSV (operator session only).

The rows are streamed from a database cursor as they are read, one batch in memory at a time.
Every text cell a spreadsheet would take for a formula (a nickname like `=HYPERLINK(...)`) is
neutralised with a leading apostrophe, as OWASP advises for CSV injection.
"""

from __future__ import annotations

import csv
import functools
import io
import logging
import uuid
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from typing import Any

from aiohttp import web

from arena.access.auth import OperatorAuth
from arena.jsonapi import json_error
from arena.store import Store, StoreUnavailable
from arena.store.export import GAME_COLUMNS

_LOGGER = logging.getLogger(__name__)

# What a spreadsheet starts a formula (or a DDE command) with, the tab and CR included.
_FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")


class _ClientGone(Exception):
    """The browser closed the download (not an OSError: that would read as the database's)."""


def safe_cell(value: Any) -> str | int | float:
    """A value as a CSV cell: text that could start a formula gets a leading apostrophe."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return value  # written by the csv module as a number, never a formula
    if isinstance(value, datetime):
        return value.astimezone(UTC).isoformat(timespec="milliseconds")
    if isinstance(value, uuid.UUID):
        return str(value)
    if isinstance(value, list | tuple):
        value = " ".join(str(v) for v in value)
    text = str(value)
    return "'" + text if text.startswith(_FORMULA_STARTS) else text


def csv_lines(rows: Sequence[Sequence[Any]]) -> bytes:
    """Rows as CSV (RFC 4180: CRLF line ends, quotes where needed), every cell made safe."""
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerows([safe_cell(v) for v in row] for row in rows)
    return out.getvalue().encode("utf-8")


async def games_csv(
    auth: OperatorAuth, store: Callable[[], Store], request: web.Request
) -> web.StreamResponse:
    """Every stored game, oldest first: a header row, then one row per game."""
    await auth.require(request)
    day = datetime.now(UTC).strftime("%Y%m%d")
    response = web.StreamResponse(
        headers={
            "Content-Type": "text/csv; charset=utf-8; header=present",
            "Content-Disposition": f'attachment; filename="arena-games-{day}.csv"',
            "Cache-Control": "no-store",
        }
    )

    async def write(rows: Sequence[Sequence[Any]]) -> None:
        try:
            if not response.prepared:
                await response.prepare(request)
                await response.write(csv_lines([GAME_COLUMNS]))
            await response.write(csv_lines(rows))
        except ConnectionError as err:
            raise _ClientGone from err

    try:
        count = await store().each_game_batch(write)
    except _ClientGone:
        return response
    except StoreUnavailable:
        if not response.prepared:
            raise json_error(web.HTTPServiceUnavailable, "database unavailable") from None
        # The header and some rows are sent. The connection is dropped before the body's last
        # chunk, so the browser reports a failed download, never a short file that looks whole
        # (an error raised now would reach the client as nothing at all: it would wait).
        _LOGGER.warning("games.csv: the database went away mid-export; the download is cut off")
        if request.transport is not None:
            request.transport.abort()
        return response
    if not response.prepared:  # no games yet: the header alone
        await write([])
    await response.write_eof()
    _LOGGER.info("operator exported %d games as CSV", count)
    return response


def setup_exports(app: web.Application, auth: OperatorAuth, store: Callable[[], Store]) -> None:
    """Register the export routes (operator only, by `auth`) over `store()`."""
    app.router.add_get("/api/games.csv", functools.partial(games_csv, auth, store))
