"""Seats: one robot per claim, tokens that hold nothing once released, the grace period, and the
one nickname slot per game; the operator's difficulty names are the rules'."""

from __future__ import annotations

from arena.access.seats import Seats
from arena.game import Difficulty
from arena.hub.operator import DIFFICULTIES, countdown_value


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_claims_take_the_first_free_robot_once() -> None:
    seats = Seats(Clock())
    free = {"r1": False, "r2": True, "r3": True}
    a = seats.claim(free, free.__getitem__)
    b = seats.claim(free, free.__getitem__)
    c = seats.claim(free, free.__getitem__)
    assert (a.robot, b.robot, c) == ("r2", "r3", None)
    assert a.token != b.token and a.player != a.token
    assert (
        seats.of_token(a.token) is a
        and seats.of_robot("r3") is b
        and seats.of_player(a.player) is a
    )
    assert seats.of_token("forged") is None and seats.of_token(None) is None


def test_reserved_robots_are_not_claimed_until_given_back() -> None:
    seats = Seats(Clock())
    seats.reserve(["r1", "r2"], "in a mission run")
    assert seats.reserved() == {"r1": "in a mission run", "r2": "in a mission run"}
    assert seats.claim(["r1", "r2"], lambda r: True) is None
    seats.unreserve(["r2", "r3"])  # r3 was never reserved: nothing to give back
    assert seats.reserved() == {"r1": "in a mission run"}
    assert seats.claim(["r1", "r2"], lambda r: True).robot == "r2"


def test_release_tells_listeners_once_and_the_token_is_dead() -> None:
    seats = Seats(Clock())
    heard = []
    unsubscribe = seats.on_release(lambda seat, why: heard.append((seat.robot, why)))
    seat = seats.claim(["r1"], lambda r: True)
    assert seats.release(seat, "kicked") and not seats.release(seat, "kicked")
    assert heard == [("r1", "kicked")] and seats.of_token(seat.token) is None
    unsubscribe()
    seats.release(seats.claim(["r1"], lambda r: True), "left")
    assert heard == [("r1", "kicked")]


def test_a_seat_waits_for_its_browser_then_expires() -> None:
    clock = Clock()
    seats = Seats(clock, grace_s=30.0)
    seat = seats.claim(["r1"], lambda r: True)
    seats.attach(seat, "s1")
    seats.attach(seat, "s2")
    seats.detach(seat, "s1")
    clock.t = 100.0
    assert seats.expire() == []  # one connection is still open
    seats.detach(seat, "s2")
    clock.t = 129.0
    assert seats.expire() == []
    clock.t = 131.0
    assert seats.expire() == [seat] and len(seats) == 0


def test_one_nickname_slot_per_game() -> None:
    seats = Seats(Clock())
    assert seats.mark_registered("g1") and not seats.mark_registered("g1")
    assert seats.registered("g1") and not seats.registered("g2")


def test_operator_values_match_the_rules() -> None:
    assert tuple(d.value for d in Difficulty) == DIFFICULTIES
    assert countdown_value({"seconds": None}) is None
    assert countdown_value({"seconds": 12}) == 12.0
    for bad in ({"seconds": -1}, {"seconds": float("nan")}, {"seconds": True}, {}, 5):
        assert isinstance(countdown_value(bad), str), bad
