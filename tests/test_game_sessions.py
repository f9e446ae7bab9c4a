"""Player sessions on the live server: Start claims a robot, cookies that lie or outlived their seat,
the last robot claimed twice at once, a reload, and who may drive what over `/control` and `/game`."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
import socketio

from arena.access.auth import COOKIE_NAME
from arena.app.keys import SEATS
from tests.game_server_kit import game_arena
from tests.operator_kit import operator_cookie
from tests.polling import eventually

pytestmark = pytest.mark.slow


async def test_start_binds_a_robot_and_refuses_liars(pg_database: str, tmp_path: Path) -> None:
    async with game_arena(tmp_path, pg_database) as arena:
        # One robot is taken; two browsers press Start on the last one at once: exactly one wins.
        a, b, c = [await arena.browser() for _ in range(3)]
        first = [await a.post("/api/start")]
        race = await asyncio.gather(b.post("/api/start"), c.post("/api/start"))
        assert sorted(status for status, _ in race) == [200, 409]
        winner, loser = (b, c) if race[0][0] == 200 else (c, b)
        first.append(next(answer for answer in race if answer[0] == 200))
        assert sorted(body["robot"] for _, body in first) == ["r1", "r2"]
        status, body = await loser.post("/api/start")
        assert status == 409 and body["error"].startswith("no robot free")
        # A reload (the same cookie) keeps the robot.
        again = await a.post("/api/start")
        assert again == first[0]
        status, me = await a.get("/api/player")
        assert me["seat"] == first[0][1]

        cookie = next(m for m in a.http.cookie_jar if m.key == COOKIE_NAME)
        assert cookie["httponly"] and cookie["samesite"] == "Strict"

        # A forged cookie holds nothing: /game refuses it; so does no cookie at all.
        stranger = await arena.browser()
        for forged in (f"{COOKIE_NAME}=bm90IGEgcmVhbCBzZXNzaW9u", ""):
            with pytest.raises(socketio.exceptions.ConnectionError):
                await stranger.connect("/game", cookie=forged)
        status, me = await stranger.get("/api/player")
        assert me == {"seat": None, "last_game": None}

        # The player connects; a reused cookie after its seat is gone no longer plays.
        await a.connect("/game")
        welcome = await a.wait("welcome")
        assert welcome["robot"] == first[0][1]["robot"]
        assert welcome["player"] == first[0][1]["player"]
        assert welcome["world"]["bounds"] == {
            "x_min": -1.5,
            "y_min": -1.0,
            "x_max": 1.5,
            "y_max": 1.0,
        }
        camera = welcome["camera"]
        assert (camera["robot"], camera["width"], camera["height"]) == (welcome["robot"], 640, 480)
        assert camera["mount"]["height"] == 0.1  # the marker's height, no offset
        assert camera["intrinsics"] is None and "no camera_calibration" in camera["reason"]
        # The robot's video comes from the relay; this robot has no camera, and says so.
        video = await a.wait("video")
        assert video == {
            "robot": welcome["robot"],
            "status": "no camera",
            "reason": video["reason"],
            "hint": "",  # the player page says "Your robot has no camera" itself
        }
        old_cookie = a.cookie
        assert (await a.post("/api/leave"))[0] == 200
        await a.wait("released", lambda m: m["reason"] == "left")
        with pytest.raises(socketio.exceptions.ConnectionError):
            await stranger.connect("/game", cookie=old_cookie)
        # The loser gets the robot that a let go; the winner keeps theirs.
        assert (await loser.post("/api/start"))[1]["robot"] == first[0][1]["robot"]
        assert (await winner.post("/api/start"))[1] == first[1][1]


async def test_a_seat_expires_when_its_browser_stays_away(pg_database: str, tmp_path: Path) -> None:
    async with game_arena(tmp_path, pg_database, robots=1) as arena:
        arena.live.app[SEATS].grace_s = 0.5
        a = await arena.browser()
        await a.start()
        client = await a.connect("/game")
        await a.wait("welcome")
        await client.disconnect()
        seats = arena.live.app[SEATS]
        await eventually(lambda: len(seats) == 0, timeout_s=20)
        # The expired cookie is refused, and the robot is free for someone else.
        with pytest.raises(socketio.exceptions.ConnectionError):
            await a.connect("/game")
        assert (await (await arena.browser()).post("/api/start"))[0] == 200


async def test_control_drives_only_your_own_robot(pg_database: str, tmp_path: Path) -> None:
    async with game_arena(tmp_path, pg_database) as arena:
        a = await arena.browser()
        mine = (await a.start())["robot"]
        other = "r2" if mine == "r1" else "r1"
        control = await a.connect("/control")

        async def drive(robot: str) -> dict:
            return await control.call(
                "drive", {"robot": robot, "left": 1.0, "right": 1.0}, namespace="/control"
            )

        refused = await drive(other)
        assert refused == {
            "ok": False,
            "error": f"robot {other!r} is not yours (yours is {mine!r})",
        }
        assert await drive(mine) == {"ok": True}
        await eventually(lambda: arena.robots[mine].last_command is not None)
        assert arena.robots[other].last_command is None

        # On /game the robot comes from the seat: a `robot` key is refused, not obeyed.
        game = await a.connect("/game")
        ack = await game.call(
            "drive", {"robot": other, "left": 1.0, "right": 1.0}, namespace="/game"
        )
        assert ack["ok"] is False and "drive needs {left, right}" in ack["error"]
        assert arena.robots[other].last_command is None

        # A seated player may press emergency stop (a stranger may not); only the operator lifts it.
        stranger = await arena.browser()
        emergency = await stranger.connect("/control")
        refused = await emergency.call("emergency_stop", namespace="/control")
        assert refused["ok"] is False and "only the operator and seated players" in refused["error"]
        assert (await control.call("emergency_stop", namespace="/control"))["ok"] is True
        assert (await drive(mine))["error"] == "emergency stop in force"
        resume = await control.call("resume", namespace="/control")
        assert resume["ok"] is False and "only the operator" in resume["error"]
        operator = await stranger.connect("/control", cookie=await operator_cookie(arena.base_url))
        assert await operator.call("resume", namespace="/control") == {"ok": True}
        # The operator drives any robot.
        ack = await operator.call(
            "drive", {"robot": other, "left": 0.5, "right": 0.5}, namespace="/control"
        )
        assert ack == {"ok": True}


async def test_the_player_gets_their_robots_video_until_the_seat_goes(
    pg_database: str, tmp_path: Path
) -> None:
    async with game_arena(tmp_path, pg_database, robots=1, robot_camera=True) as arena:
        a = await arena.browser()
        await a.start()
        await a.connect("/game")
        await a.wait("welcome")
        header, jpeg = await a.wait("frame", timeout_s=15)
        assert header["robot"] == "r1" and (header["width"], header["height"]) == (640, 480)
        assert jpeg[:2] == b"\xff\xd8"  # the camera's JPEG bytes, as they came
        await eventually(lambda: len(a.received["frame"]) >= 3, timeout_s=10)
        info = await a.wait("camera_info")
        assert (info["robot"], info["width"], info["height"]) == ("r1", 640, 480)
        # Released (the player quits): the frames stop.
        assert (await a.post("/api/leave"))[0] == 200
        await a.wait("released")
        await asyncio.sleep(0.5)
        count = len(a.received["frame"])
        await asyncio.sleep(1.0)
        assert len(a.received["frame"]) <= count + 1


async def test_a_player_that_wants_no_video_gets_none_and_its_camera_is_not_pulled(
    pg_database: str, tmp_path: Path
) -> None:
    async with game_arena(tmp_path, pg_database, robots=1, robot_camera=True) as arena:
        camera = arena.robot_camera
        assert camera is not None
        bot = await arena.browser()
        await bot.start()
        await bot.connect("/game", auth={"video": False})  # as arena/sim/players/bots.py does
        await bot.wait("welcome")
        await asyncio.sleep(1.5)
        assert "frame" not in bot.received and "video" not in bot.received
        assert camera.connections == 0  # nobody pulls the robot's camera
        # The same seat from a page that shows the video: it comes.
        page = await bot.connect("/game")
        assert page.connected
        await eventually(lambda: len(bot.received.get("frame", [])) >= 2, timeout_s=15)
        assert camera.connections == 1
