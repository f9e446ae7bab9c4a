"""The demo's bot players: `count` bots that play game after game through the real pages' API.

Each bot presses Start like a browser (arena.sim.players.bots.Bot), plays until its game is over, then
leaves and presses Start again a moment later. With `wait_for_person` the bots wait before each
game until somebody holds a seat in the lobby (a person pressed Start on the home page), so one
person gets a multi-player game and, once it is over, can start the next (bots playing on alone
would hold the arena for a whole game); without it (`--headless`) they start at once and a game
starts by itself.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import AsyncIterator
from typing import Any

import aiohttp

from arena.sim.players.bots import Bot
from arena.tasks import start_task, stop_tasks

_LOGGER = logging.getLogger(__name__)

RETRY_S = 2.0  # after a refused Start (no free robot, game running) or a lost connection
BETWEEN_GAMES_S = 1.0
LOBBY_STATES = ("lobby", "countdown")  # `GET /api/game`'s states a player can still join


def someone_in_the_lobby(game: dict[str, Any]) -> bool:
    """`GET /api/game`'s answer shows a game that can still be joined with somebody in it."""
    return game.get("state") in LOBBY_STATES and bool(game.get("players"))


class BotTeam:
    """Keeps `count` bots playing against the server at `base_url`."""

    def __init__(self, base_url: str, count: int, wait_for_person: bool = False) -> None:
        """Nothing runs until `run`."""
        self.base_url = base_url
        self.count = count
        self.wait_for_person = wait_for_person
        self.bots: dict[int, Bot] = {}
        self.games_over = 0
        self.snapshots = 0

    def robots(self) -> set[str]:
        """The robots the bots hold now."""
        return {bot.robot for bot in self.bots.values() if bot.robot is not None}

    async def run(self) -> None:
        """Play until cancelled."""
        async with asyncio.TaskGroup() as group:
            for slot in range(self.count):
                group.create_task(self._keep_playing(slot), name=f"demo-bot-{slot + 1}")

    async def _until_a_person_plays(self) -> None:
        """Poll `GET /api/game` until somebody is in the lobby of a game (a game still running
        or over, whoever is in it, does not count: that is the one the bot just left)."""
        async with aiohttp.ClientSession() as http:
            while True:
                with contextlib.suppress(aiohttp.ClientError, ValueError):
                    async with http.get(f"{self.base_url}/api/game") as response:
                        game: dict[str, Any] = await response.json(content_type=None)
                    if response.status == 200 and someone_in_the_lobby(game):
                        return
                await asyncio.sleep(0.5)

    async def _keep_playing(self, slot: int) -> None:
        """One bot after another in this slot: start, play until game over, leave, again."""
        while True:
            if self.wait_for_person:
                await self._until_a_person_plays()
            bot = Bot(self.base_url, f"bot{slot + 1}")
            self.bots[slot] = bot
            try:
                await bot.start()
                _LOGGER.info("demo: bot%d plays %s", slot + 1, bot.robot)
                # The bot keeps no event for these; a 0.2 s look is plenty.
                while bot.stats.game_over is None and bot.sio.connected:  # noqa: ASYNC110
                    await asyncio.sleep(0.2)
                if bot.stats.game_over is not None:
                    self.games_over += 1
                pause = BETWEEN_GAMES_S
            except (RuntimeError, aiohttp.ClientError, OSError, ValueError) as err:
                _LOGGER.debug("demo: bot%d: %s", slot + 1, err)
                pause = RETRY_S
            except Exception as err:  # a socketio connection error: try again later
                _LOGGER.info("demo: bot%d: %s: %s", slot + 1, type(err).__name__, err)
                pause = RETRY_S
            finally:
                self.snapshots += bot.stats.snapshots
                await bot.close()
                self.bots.pop(slot, None)
            await asyncio.sleep(pause)


@contextlib.asynccontextmanager
async def bots_playing(team: BotTeam | None) -> AsyncIterator[BotTeam | None]:
    """The team playing in a task until leaving (no team: nothing)."""
    if team is None or team.count == 0:
        yield team
        return
    task = start_task(team.run(), "demo-bots")
    try:
        yield team
    finally:
        await stop_tasks(task)
