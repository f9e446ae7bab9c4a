"""The demo's bots, beside a person: they join a game somebody is in, and never start one alone."""

from __future__ import annotations

from arena.sim.demo.bots import someone_in_the_lobby

PERSON = [{"robot": "robot1", "lives": 3, "alive": True, "kills": 0}]


def test_bots_join_a_lobby_or_countdown_that_somebody_is_in() -> None:
    assert someone_in_the_lobby({"state": "lobby", "players": PERSON})
    assert someone_in_the_lobby({"state": "countdown", "players": PERSON})


def test_bots_wait_for_a_person_again_after_each_game() -> None:
    # The game the bot just left is over (its players still listed) or a new one is empty.
    assert not someone_in_the_lobby({"state": "over", "players": PERSON})
    assert not someone_in_the_lobby({"state": "running", "players": PERSON})
    assert not someone_in_the_lobby({"state": "lobby", "players": []})
    assert not someone_in_the_lobby({})
