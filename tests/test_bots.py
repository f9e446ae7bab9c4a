"""The bot policy on `/game` snapshots: aim and fire, back away, go for health, rest when frozen."""

from __future__ import annotations

import math

import pytest
import socketio

from arena.sim.players.bots import Decision, GameClient, decide


def _snapshot(zombies=(), pickups=(), lives=3, yaw=0.0, frozen=None) -> dict:
    xs = [z[0] for z in zombies]
    return {
        "players": [
            {"id": "p", "pose": [0.0, 0.0, yaw], "alive": True, "frozen": frozen, "lives": lives}
        ],
        "zombies": {"x": xs, "y": [z[1] for z in zombies], "state": [z[2] for z in zombies]},
        "pickups": list(pickups),
    }


def test_lined_up_zombie_is_shot_and_one_to_the_left_turns_the_robot_left() -> None:
    ahead = decide(_snapshot([(1.0, 0.0, 1)]), "p")
    assert ahead.fire and abs(ahead.left - ahead.right) < 1e-9
    left = decide(_snapshot([(0.0, 1.0, 1)]), "p")
    assert not left.fire and left.right > left.left  # counter-clockwise
    # The nearest one counts; dying ones do not.
    near = decide(_snapshot([(0.0, -1.0, 1), (0.5, 0.0, 3), (2.0, 0.0, 1)]), "p")
    assert near.left > near.right  # turning right, toward (0, -1)


def test_a_close_zombie_makes_it_back_away() -> None:
    close = decide(_snapshot([(0.2, 0.0, 2)]), "p")
    assert close.left < 0 and close.right < 0 and close.fire


def test_health_when_hurt_and_safe_nothing_when_frozen() -> None:
    hurt = decide(
        _snapshot([(2.0, 2.0, 1)], [{"kind": "health", "x": 0.0, "y": 0.5}], lives=1), "p"
    )
    assert hurt.right > hurt.left and hurt.left + hurt.right > 0  # forward and left
    assert decide(_snapshot([(1.0, 0.0, 1)], frozen="link_down"), "p") == Decision()
    assert decide(_snapshot(yaw=math.pi), "p") == Decision()
    assert decide({"players": []}, "p") == Decision()


async def test_a_video_frame_is_dispatched_and_a_stray_attachment_is_dropped() -> None:
    client, got = GameClient(), []

    async def on_frame(header: dict, data: bytes) -> None:
        got.append((header, data))

    client.on("frame", on_frame, namespace="/game")
    # The relay's frame: the event with a placeholder, then the JPEG as its own message.
    await client._handle_eio_message('51-/game,["frame",{"seq":1},{"_placeholder":true,"num":0}]')
    await client._handle_eio_message(b"\xff\xd8jpeg")
    assert got == [({"seq": 1}, b"\xff\xd8jpeg")]
    # A JPEG whose event was forgotten with a closing connection: nothing to dispatch, no error
    # (python-socketio's own client raises in a task nobody awaits, which asyncio logs as ERROR).
    await client._handle_eio_message(b"\xff\xd8jpeg")
    with pytest.raises(ValueError):
        await socketio.AsyncClient()._handle_eio_message(b"\xff\xd8jpeg")
    assert len(got) == 1
