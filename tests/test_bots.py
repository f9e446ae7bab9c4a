"""The bot policy on `/game` snapshots: aim and fire, back away, go for health, rest when frozen."""

from __future__ import annotations

import math

from arena.sim.bots import Decision, decide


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
