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
from collections.abc import Callable
from typing import Any

from aiohttp import web

from arena.access.auth import OperatorAuth
from arena.bus import BOARDS_CHANGED, Bus
from arena.jsonapi import json_error, read_body
from arena.model.jsonable import to_jsonable
from arena.store import Store, StoreUnavailable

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


class BoardRoutes:
    """The operator's board routes over the store (`store()`, opened by its context), the session
    and the bus the kiosk hears a change on."""

    def __init__(self, store: Callable[[], Store], auth: OperatorAuth, bus: Bus) -> None:
        self._store = store
        self._auth = auth
        self._bus = bus

    async def _change(self, request: web.Request, key: str, action: str) -> web.Response:
        """Check the operator and the body, make the change, log it and tell the kiosk."""
        who = await self._auth.require_who(request)
        value = await _body(request, key)
        store = self._store()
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
            self._bus.publish(BOARDS_CHANGED, action)
        return web.json_response({"ok": True, "changed": changed})

    async def board_state(self, request: web.Request) -> web.Response:
        """The hidden nicknames and the newest lines of the board log."""
        await self._auth.require(request)
        try:
            state = await self._store().board_state()
        except StoreUnavailable:
            raise json_error(web.HTTPServiceUnavailable, "database unavailable") from None
        return web.json_response(to_jsonable(state))

    async def hide(self, request: web.Request) -> web.Response:
        """Hide a nickname from every board."""
        return await self._change(request, "nickname", "hide")

    async def show(self, request: web.Request) -> web.Response:
        """Show a hidden nickname again."""
        return await self._change(request, "nickname", "show")

    async def reset(self, request: web.Request) -> web.Response:
        """Reset one board (or every board)."""
        return await self._change(request, "players", "reset")


def setup_boards(app: web.Application, routes: BoardRoutes) -> None:
    """Register the board routes."""
    app.router.add_get("/api/operator/boards", routes.board_state)
    app.router.add_post("/api/operator/boards/hide", routes.hide)
    app.router.add_post("/api/operator/boards/show", routes.show)
    app.router.add_post("/api/operator/boards/reset", routes.reset)
