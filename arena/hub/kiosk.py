"""Socket.IO `/kiosk` (public, read-only): the high-score boards and statistics.

On connect and within a second of every game that ends (or gets its nickname) the kiosk gets
`scores {boards: {"<players>": {all: [...], today: [...]}}, statistics}` (or `{error}` while the
database is away). Anything a kiosk sends is ignored.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from typing import Any

import socketio

from arena.hub import acks

NAMESPACE = "/kiosk"


class ListenOnlyNamespace(socketio.AsyncNamespace):
    """A namespace whose clients only watch: connect and disconnect are handled, every other
    event is answered with `refusal` (None: no answer)."""

    refusal: Any = None

    async def trigger_event(self, event: Any, *args: Any) -> Any:
        """Only connect and disconnect mean anything here."""
        if event in ("connect", "disconnect"):
            return await super().trigger_event(event, *args)
        return self.refusal


class KioskNamespace(ListenOnlyNamespace):
    """Anyone may watch the boards."""

    refusal = acks.refused("the kiosk only listens")

    def __init__(self, boards: Callable[[], Awaitable[dict[str, Any]]]) -> None:
        """`boards()`: the current boards (arena.hub.game_push.GamePush.boards)."""
        super().__init__(NAMESPACE)
        self._boards = boards

    async def on_connect(self, sid: str, environ: dict, auth: Any = None) -> None:
        """Send the boards as they are now."""
        await self.emit("scores", await self._boards(), to=sid)
