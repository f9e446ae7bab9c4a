"""A bot against the real game server: it leaves when told, even when its cancel is lost."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import pytest

from arena.sim.players.bots import Bot
from tests.game_server_kit import game_arena
from tests.operator_kit import operator_cookie

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]


async def test_close_returns_when_the_cancel_of_a_send_is_lost(
    pg_database: str, tmp_path: Path
) -> None:
    async with game_arena(tmp_path, pg_database, robots=1) as arena:
        bot = Bot(arena.base_url, "bot1")
        sending = asyncio.Event()
        send = bot._send

        async def send_losing_the_cancel(event: str, data: Any = None) -> None:
            # What asyncio.wait_for does on Python 3.11 when the cancel and the ack land
            # together: the ack wins and the cancel is gone.
            sending.set()
            try:
                await send(event, data)
                await asyncio.sleep(0.2)
            except asyncio.CancelledError:
                pass

        bot._send = send_losing_the_cancel  # type: ignore[method-assign]
        await bot.start()
        console = await (await arena.browser()).connect(
            "/operator", cookie=await operator_cookie(arena.base_url)
        )
        await arena.wait_game(lambda g: len(g["players"]) == 1)
        assert await console.call("start", namespace="/operator") == {"ok": True}
        await asyncio.wait_for(sending.wait(), 20)  # it readies and drives
        sending.clear()
        await asyncio.wait_for(sending.wait(), 5)
        await asyncio.wait_for(bot.close(), 5)  # a lost cancel no longer keeps it playing
        assert not bot.sio.connected
