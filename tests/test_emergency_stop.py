"""The emergency stop on `/control` against the real game server and simulated robots: a player
stops their own robot; stopping every robot is the operator's and the seated players' (a few
times each), logged with who pressed it; lifting it is the operator's."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from arena.app.keys import ROBOTS
from arena.hub.control import PLAYER_STOPS
from tests.game_server_kit import game_arena
from tests.operator_kit import operator_cookie
from tests.polling import eventually

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]


def stop_lines(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.getMessage().startswith("emergency stop")]


async def test_who_may_stop_every_robot_and_how_often(
    pg_database: str, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.INFO, "arena.hub.control")
    caplog.set_level(logging.INFO, "arena.hub.operator")
    async with game_arena(tmp_path, pg_database) as arena:
        gateway = arena.live.app[ROBOTS].gateway
        stranger = await (await arena.browser()).connect("/control")
        refused = await stranger.call("emergency_stop", namespace="/control")
        assert refused["ok"] is False and "only the operator and seated players" in refused["error"]
        assert not gateway.halted

        player = await arena.browser()
        mine = (await player.start())["robot"]
        control = await player.connect("/control")
        # `stop` stops the player's own robot, driven or not from this connection.
        stops = arena.robots[mine].stops
        assert await control.call("stop", namespace="/control") == {"ok": True}
        await eventually(lambda: arena.robots[mine].stops > stops)

        operator = await (await arena.browser()).connect(
            "/control", cookie=await operator_cookie(arena.base_url)
        )
        for _ in range(PLAYER_STOPS):
            ack = await control.call("emergency_stop", namespace="/control")
            assert ack == {"ok": True, "stopped": 2}
            assert gateway.halted
            # Pressed again while it holds: nothing more is stopped, nothing counted.
            assert await control.call("emergency_stop", namespace="/control") == {
                "ok": True,
                "stopped": 0,
            }
            lifted = await control.call("resume", namespace="/control")
            assert lifted["ok"] is False and "only the operator" in lifted["error"]
            assert await operator.call("resume", namespace="/control") == {"ok": True}
        # One player cannot keep the arena stopped by pressing again after each resume.
        ack = await control.call("emergency_stop", namespace="/control")
        assert ack["ok"] is False and f"{PLAYER_STOPS} times" in ack["error"], ack
        assert not gateway.halted
        # The operator's own stop is never limited.
        assert (await operator.call("emergency_stop", namespace="/control"))["ok"] is True
        assert gateway.halted

        console = await (await arena.browser()).connect(
            "/operator", cookie=await operator_cookie(arena.base_url)
        )
        assert (await console.call("resume", namespace="/operator"))["ok"] is True
        assert (await console.call("emergency_stop", namespace="/operator"))["ok"] is True

        lines = stop_lines(caplog)
        assert "emergency stop by the operator (127.0.0.1, console): 2 robots stopped" in lines
        by_player = [line for line in lines if f"by the player of {mine} (127.0.0.1)" in line]
        assert len(by_player) == PLAYER_STOPS, lines
        assert (
            sum(line.startswith("emergency stop by the operator (127.0.0.1)") for line in lines)
            == 1
        )
        lifted = [
            line for line in lines if line == "emergency stop lifted by the operator (127.0.0.1)"
        ]
        assert len(lifted) == PLAYER_STOPS, lines
