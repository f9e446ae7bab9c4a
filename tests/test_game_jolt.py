"""A zombie's hit felt on the real robot, end to end: the live server with a simulated TCP robot."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from tests.game_server_kit import game_arena
from tests.polling import eventually

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]

MINE = (0.4, -0.4)  # the player's own drive: a slow turn on the spot
JOLT_S = 0.3


async def test_a_zombie_hit_jolts_the_robot_within_its_wheel_limits_then_its_driver_drives_again(
    pg_database: str, tmp_path: Path
) -> None:
    # The jolt asks for 30 rad/s; the robot's wheels allow 20 (its default max_wheel_speed_rad_s).
    # Zombies may spawn near the robot and walk fast, so the first hit comes soon.
    game = {
        "jolt_wheel_rad_s": 30,
        "jolt_s": JOLT_S,
        "spawn_min_distance_m": 0.3,
        "difficulty": "hard",
    }
    async with game_arena(tmp_path, pg_database, robots=1, game=game) as arena:
        limit = arena.live.config.robots[0].max_wheel_speed_rad_s
        browser = await arena.browser()
        robot = (await browser.start())["robot"]
        game = await browser.connect("/game")
        await browser.wait("welcome")
        assert await game.call("ready", namespace="/game") == {"ok": True}
        await arena.wait_game(lambda g: g["state"] == "running")
        sim = arena.robots[robot]
        assert sim.commands is not None
        answers: list[dict] = []

        async def drive_until(done, timeout_s: float) -> None:
            """Drive as a browser does (every 50 ms) until `done()`."""
            loop = asyncio.get_running_loop()
            deadline = loop.time() + timeout_s
            while not done():
                assert loop.time() < deadline, "timed out driving"
                drive = {"left": MINE[0], "right": MINE[1]}
                answers.append(await game.call("drive", drive, namespace="/game"))
                await asyncio.sleep(0.05)

        # Drive while the zombies come; stop at the first hit that reached the browser.
        await drive_until(lambda: browser.events("player_hit"), 60.0)
        hit = browser.events("player_hit")[0]
        assert hit["robot"] == robot and hit["lives"] == 2
        jolts = [c for c in sim.commands if (c.left, c.right) != MINE]
        assert jolts, "the robot never got the jolt"
        jolt = jolts[0]
        # A brief pulse, ended by the robot itself: the jolt's ttl, less what it waited behind the
        # gateway's drive throttle (it ends when it would have, not later).
        assert 0 < jolt.ttl_s <= JOLT_S
        assert max(abs(jolt.left), abs(jolt.right)) == pytest.approx(limit)  # clamped to the wheels
        wire = next(e for e in browser.events("jolt") if e["robot"] == robot)
        assert (wire["left"], wire["right"]) == pytest.approx((jolt.left, jolt.right))
        # While it lasts the browser is told why; then the player's own drive reaches the robot.
        jolted = sim.commands.index(jolt)
        await drive_until(lambda: MINE in [(c.left, c.right) for c in sim.commands[jolted:]], 10.0)
        refused = [a for a in answers if not a["ok"]]
        assert all(a["error"] == "hit: the controls are back in a moment" for a in refused)
        await eventually(lambda: sim.wheels == MINE, 5.0)
