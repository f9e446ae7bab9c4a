"""The operator's care of the high-score boards (operator session only; each change logged).

- `GET /api/operator/boards`: `{"hidden": [{nickname, hidden_at, hidden_by}], "log": [...]}`
- `POST /api/operator/boards/hide {"nickname"}` and `.../show {"nickname"}`: a nickname off
  every board (its entries now and later, whatever the case) or back on them
- `POST /api/operator/boards/reset {"players": 1-10 | null}`: the entries so far off that
  board (null: every board); games and statistics stay

Each change goes to the kiosk at once (its next push), and into the board log and the server log
with who made it.
"""

from __future__ import annotations

import json
import logging
from typing import Any

from aiohttp import web

from arena.bus import BOARDS_CHANGED
from arena.jsonapi import json_error, read_body
from arena.keys import BUS, OPERATOR, STORE
from arena.model.jsonable import to_jsonable
from arena.store import StoreUnavailable

_LOGGER = logging.getLogger(__name__)
MAX_BODY_BYTES = 1024


async def _body(request: web.Request, key: str) -> Any:
    """The value of `key` in a JSON object body that has only that key (400 otherwise)."""
    raw = await read_body(request, MAX_BODY_BYTES, web.HTTPBadRequest)
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        data = None
    if not isinstance(data, dict) or set(data) != {key}:
        raise json_error(web.HTTPBadRequest, f'body must be {{"{key}": ...}}')
    return data[key]


async def _change(request: web.Request, key: str, action: str) -> web.Response:
    """Check the operator and the body, make the change, log it and tell the kiosk."""
    who = await request.app[OPERATOR].require_who(request)
    value = await _body(request, key)
    store = request.app[STORE]
    try:
        if action == "reset":
            await store.reset_board(value, who)
            changed = True
        elif action == "hide":
            changed = await store.hide_nickname(value, who)
        else:
            changed = await store.show_nickname(value, who)
    except ValueError as err:
        raise json_error(web.HTTPBadRequest, str(err)) from None
    except StoreUnavailable:
        raise json_error(web.HTTPServiceUnavailable, "database unavailable") from None
    if changed:
        what = f"board {value}" if action == "reset" and value else repr(value)
        _LOGGER.warning("%s: %s %s", who, action, "every board" if value is None else what)
        request.app[BUS].publish(BOARDS_CHANGED, action)
    return web.json_response({"ok": True, "changed": changed})


async def board_state(request: web.Request) -> web.Response:
    """The hidden nicknames and the newest lines of the board log."""
    await request.app[OPERATOR].require(request)
    try:
        state = await request.app[STORE].board_state()
    except StoreUnavailable:
        raise json_error(web.HTTPServiceUnavailable, "database unavailable") from None
    return web.json_response(to_jsonable(state))


async def hide(request: web.Request) -> web.Response:
    """Hide a nickname from every board."""
    return await _change(request, "nickname", "hide")


async def show(request: web.Request) -> web.Response:
    """Show a hidden nickname again."""
    return await _change(request, "nickname", "show")


async def reset(request: web.Request) -> web.Response:
    """Reset one board (or every board)."""
    return await _change(request, "players", "reset")


def setup_boards(app: web.Application) -> None:
    """Register the board routes."""
    app.router.add_get("/api/operator/boards", board_state)
    app.router.add_post("/api/operator/boards/hide", hide)
    app.router.add_post("/api/operator/boards/show", show)
    app.router.add_post("/api/operator/boards/reset", reset)
