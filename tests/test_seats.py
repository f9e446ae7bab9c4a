"""Seats: one robot per claim, tokens that hold nothing once released, the grace period, and the
one nickname slot per game; the operator's difficulty names are the rules'."""

from __future__ import annotations

import pytest

from arena.access.seats import ReleaseReason, SeatRules, Seats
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
    assert seats.release(seat, ReleaseReason.KICKED) and not seats.release(
        seat, ReleaseReason.KICKED
    )
    assert heard == [("r1", "kicked")] and seats.of_token(seat.token) is None
    unsubscribe()
    seats.release(seats.claim(["r1"], lambda r: True), ReleaseReason.LEFT)
    assert heard == [("r1", "kicked")]


def test_a_seat_waits_for_its_browser_then_expires() -> None:
    clock = Clock()
    seats = Seats(clock, grace_s=30.0)
    seat = seats.claim(["r1"], lambda r: True)
    seats.mark_ready(seat)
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


def test_one_seat_per_address_but_the_machine_itself_is_not_limited() -> None:
    seats = Seats(Clock(), rules=SeatRules(max_per_address=1))
    first = seats.claim(["r1", "r2", "r3", "r4"], lambda r: True, "127.0.0.2")
    assert first is not None and first.address == "127.0.0.2"
    refusal = seats.refusal("::ffff:127.0.0.2")
    assert refusal is not None and "game.max_seats_per_address" in refusal.reason
    assert refusal.retry_after_s is None
    assert seats.refusal("127.0.0.3") is None
    for local in ("127.0.0.1", "127.0.0.1", "::1"):
        assert seats.refusal(local) is None
        assert seats.claim(["r1", "r2", "r3", "r4"], lambda r: True, local) is not None
    seats.release(first, ReleaseReason.LEFT)
    assert seats.refusal("127.0.0.2") is None


def test_a_kicked_browser_and_its_address_wait_the_cool_down() -> None:
    clock = Clock()
    seats = Seats(clock, rules=SeatRules(max_per_address=2, kick_cooldown_s=60.0))
    kicked = seats.claim(["r1"], lambda r: True, "127.0.0.2")
    local = seats.claim(["r2"], lambda r: True, "127.0.0.1")
    assert kicked is not None and local is not None
    seats.release(kicked, ReleaseReason.KICKED)
    seats.release(local, ReleaseReason.KICKED)
    clock.t = 59.0
    for address, token in (("127.0.0.2", None), ("127.0.0.9", kicked.token)):
        refusal = seats.refusal(address, token)
        assert refusal is not None and refusal.retry_after_s == pytest.approx(1.0)
        assert "game.kick_cooldown_s" in refusal.reason
    assert seats.refusal("127.0.0.1", local.token) is not None  # that browser waits...
    assert seats.refusal("127.0.0.1") is None  # ...not every local player
    assert seats.refusal("127.0.0.3") is None
    clock.t = 60.5
    assert seats.refusal("127.0.0.2", kicked.token) is None


def test_a_seat_not_ready_in_time_goes_back_unless_a_game_is_running() -> None:
    clock = Clock()
    seats = Seats(clock, rules=SeatRules(ready_timeout_s=10.0))
    idle = seats.claim(["r1"], lambda r: True, "127.0.0.2")
    playing = seats.claim(["r2"], lambda r: True, "127.0.0.3")
    waiting = seats.claim(["r3"], lambda r: True, "127.0.0.4")
    assert idle and playing and waiting
    for seat, sid in ((idle, "a"), (playing, "b"), (waiting, "c")):
        seats.attach(seat, sid)
    seats.mark_ready(playing)
    clock.t = 9.0
    assert seats.expire() == []
    clock.t = 10.5
    released: list[tuple[str, str]] = []
    seats.on_release(lambda seat, why: released.append((seat.robot, why)))
    assert seats.expire(lobby_open=True) == [idle, waiting]
    assert released == [("r1", "not_ready"), ("r3", "not_ready")]
    assert seats.refusal("127.0.0.2") is not None  # it waits as a kicked one does
    again = seats.claim(["r1"], lambda r: True, "127.0.0.2")
    assert again is not None
    seats.attach(again, "d")
    clock.t = 100.0
    assert seats.expire(lobby_open=False) == []  # a game runs: nobody can say ready now
    clock.t = 105.0
    assert seats.expire(lobby_open=True) == []  # the clock starts again when the lobby opens
    clock.t = 110.5
    assert seats.expire(lobby_open=True) == [again] and seats.of_robot("r2") is playing
