"""ArenaSocketServer's flood accounting, packet by packet (no network)."""

from __future__ import annotations

import pytest
import socketio

from arena.hub.engine import MAX_PACKETS_PER_S, ArenaSocketServer


async def test_packets_of_a_dropped_session_are_neither_dispatched_nor_counted(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # engine.io runs each packet's handler as a task, so a flooder's packets read before its drop
    # are still handled after the session is gone; counted again, one flood read as two.
    dispatched: list[object] = []

    async def dispatch(self: socketio.AsyncServer, eio_sid: str, data: object) -> None:
        dispatched.append(data)

    monkeypatch.setattr(socketio.AsyncServer, "_handle_eio_message", dispatch)
    server = ArenaSocketServer()
    for _ in range(int(3 * MAX_PACKETS_PER_S)):
        await server._handle_eio_message("gone", '2/control,["stop"]')
    assert dispatched == []
    assert server.dropped_flooding == 0 and server.dropped_malformed == 0
