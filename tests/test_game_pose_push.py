"""`/game`'s `pose`: a seated player's own robot pose, pushed as soon as it is tracked."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from tests.game_server_kit import game_arena
from tests.polling import eventually

pytestmark = pytest.mark.slow


async def test_each_player_is_pushed_their_own_robots_tracked_pose(
    pg_database: str, tmp_path: Path
) -> None:
    async with game_arena(tmp_path, pg_database) as arena:
        a, b = await arena.browser(), await arena.browser()
        robots = {(await a.start())["robot"]: a, (await b.start())["robot"]: b}
        assert sorted(robots) == ["r1", "r2"]
        for browser in robots.values():
            await browser.connect("/game")
        _, body = await arena.live.get_json("/api/robots")  # the robots stand still
        tracked = {
            r["name"]: (r["pose"]["pose"]["x"], r["pose"]["pose"]["y"]) for r in body["robots"]
        }
        assert math.dist(tracked["r1"], tracked["r2"]) > 0.3
        for robot, browser in robots.items():
            await eventually(lambda b=browser: len(b.received.get("pose", ())) >= 5, 20.0)
            poses = browser.received["pose"]
            assert {p["robot"] for p in poses} == {robot}  # never another player's robot
            for p in poses:
                assert set(p) == {"robot", "pose", "pose_t", "seen_t", "source"}
                x, y, _ = p["pose"]
                assert math.dist((x, y), tracked[robot]) < 0.01, (p, tracked)
                assert p["seen_t"] is not None and p["seen_t"] <= p["pose_t"] + 1e-6
                assert p["source"] in ("camera", "fused", "odometry")
            times = [p["pose_t"] for p in poses]
            assert times == sorted(times) and len(set(times)) == len(times)  # each pose once
        # A player who left gets no more poses; the other one still does.
        assert (await a.post("/api/leave"))[0] == 200
        await a.wait("released", lambda m: m["reason"] == "left")
        left_with = len(a.received["pose"])
        other = robots["r2"] if robots["r1"] is a else robots["r1"]
        more = len(other.received["pose"]) + 5
        await eventually(lambda: len(other.received["pose"]) >= more, 20.0)
        assert len(a.received["pose"]) == left_with
