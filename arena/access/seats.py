"""Player seats: which browser session holds which robot, and the game it last finished.

Robots another part of the server is driving (a mission or drawing run) are reserved here too,
with the reason: no player is given one while it is, and a run does not take a robot a player holds.

A seat is made when Start claims a free robot. The browser's signed session cookie carries only
the seat's secret `token`; the server keeps the live seats, so a forged, expired or reused token
is simply unknown. The public `player` id (in snapshots and events) is a different random string.
Everything here runs on the event loop without awaiting, so two browsers claiming the last robot
at once cannot both win.
"""

from __future__ import annotations

import ipaddress
import logging
import secrets
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any

from arena.bus import Unsubscribe
from arena.config import GameConfig

if TYPE_CHECKING:  # the store package pulls in asyncpg
    from arena.store.models import GameResult

_LOGGER = logging.getLogger(__name__)

GRACE_S = 30.0  # a seat whose browser left is released after this long
MAX_FINISHED = 1024  # finished games remembered for /register
MAX_COOLING = 4096  # kicked browsers and addresses remembered (the oldest forgotten first)


class ReleaseReason(StrEnum):
    """Why a seat was released (its browser is told)."""

    LEFT = "left"  # the player quit, or their browser was gone past the grace period
    NOT_READY = "not_ready"  # never said ready in the lobby
    KICKED = "kicked"
    GAME_OVER = "game_over"


# Releases after which the browser waits before it claims again.
COOLING_REASONS = frozenset({ReleaseReason.KICKED, ReleaseReason.NOT_READY})
# The machine's own addresses are not limited: the demo seats several local players.
UNLIMITED_ADDRESSES = frozenset({"127.0.0.1", "::1"})


def _game_default(name: str) -> Any:
    """The default of a [game] key (GameConfig states them)."""
    return GameConfig.__dataclass_fields__[name].default


@dataclass(frozen=True)
class SeatRules:
    """How many seats one client address holds, how long a seat may go without its player
    saying ready, how long a kicked browser and its address wait (the [game] keys)."""

    max_per_address: int = _game_default("max_seats_per_address")
    ready_timeout_s: float = _game_default("ready_timeout_s")
    kick_cooldown_s: float = _game_default("kick_cooldown_s")

    @classmethod
    def of(cls, game: GameConfig | None) -> SeatRules:
        """The rules of `[game]` (the defaults without one)."""
        if game is None:
            return cls()
        return cls(game.max_seats_per_address, game.ready_timeout_s, game.kick_cooldown_s)


def address_key(address: str | None) -> str:
    """A client address as seats count it (an IPv4-mapped IPv6 address as its IPv4 one)."""
    if not address:
        return "?"
    try:
        parsed = ipaddress.ip_address(address.split("%", 1)[0])
    except ValueError:
        return address[:64]
    if isinstance(parsed, ipaddress.IPv6Address) and parsed.ipv4_mapped is not None:
        return str(parsed.ipv4_mapped)
    return str(parsed)


@dataclass(frozen=True, slots=True)
class Refusal:
    """Why a browser may not claim a seat now; `retry_after_s` when waiting helps."""

    reason: str
    retry_after_s: float | None = None


@dataclass(eq=False)
class Seat:
    """One claimed robot. `sids`: the Socket.IO connections of its browser on `/game`."""

    token: str
    player: str
    robot: str
    claimed_at: float
    address: str = "?"  # the client address that claimed it (address_key)
    since: float = 0.0  # when it was claimed, wall-clock (the console shows it)
    sids: set[str] = field(default_factory=set)
    left_at: float | None = None  # when its last connection went (None while connected)
    ready: bool = False  # its player said ready on /game
    unready_since: float = 0.0  # the not-ready clock: from the claim, or the lobby's opening


@dataclass(frozen=True, slots=True)
class Finished:
    """A game a session played to the end: what `/register` may put on the board once."""

    player: str
    result: GameResult


ReleaseListener = Callable[[Seat, ReleaseReason], None]


class Seats:
    """The seats of every robot, by token, player id and robot."""

    def __init__(
        self,
        clock: Callable[[], float] = time.monotonic,
        grace_s: float = GRACE_S,
        rules: SeatRules = SeatRules(),
    ):
        """No seats yet; `clock` is the server's monotonic clock."""
        self._clock = clock
        self.grace_s = grace_s
        self.rules = rules
        # token or address -> until when it may not claim (a kick), oldest first
        self._cooling: OrderedDict[str, float] = OrderedDict()
        self._by_token: dict[str, Seat] = {}
        self._by_robot: dict[str, Seat] = {}
        self._by_player: dict[str, Seat] = {}
        self._finished: OrderedDict[str, Finished] = OrderedDict()  # token -> last finished game
        self._registered: set[str] = set()  # game ids that have their nickname
        self._listeners: list[ReleaseListener] = []
        self._reserved: dict[str, str] = {}  # robot -> what it is doing instead of playing

    def __iter__(self) -> Iterator[Seat]:
        """Every seat, oldest first."""
        return iter(list(self._by_token.values()))

    def __len__(self) -> int:
        """How many robots are claimed."""
        return len(self._by_token)

    def of_token(self, token: object) -> Seat | None:
        """The seat a session cookie's token holds, or None."""
        return self._by_token.get(token) if isinstance(token, str) else None

    def of_robot(self, robot: str) -> Seat | None:
        """Who holds `robot`, or None."""
        return self._by_robot.get(robot)

    def of_player(self, player: str) -> Seat | None:
        """The seat of a public player id, or None."""
        return self._by_player.get(player)

    def refusal(self, address: str, token: object = None) -> Refusal | None:
        """Why a browser at `address` (whose cookie holds `token`, its last seat's) may not
        claim a seat now, or None: a kick's cool-down, or the address's seats are all taken."""
        now = self._clock()
        while self._cooling and next(iter(self._cooling.values())) <= now:
            self._cooling.popitem(last=False)
        key = address_key(address)
        limited = key not in UNLIMITED_ADDRESSES
        for who in (token if isinstance(token, str) else None, key if limited else None):
            until = self._cooling.get(who) if who is not None else None
            if until is not None and until > now:
                return Refusal(
                    f"your last robot was taken back (kicked, or not ready in time): wait "
                    f"{until - now:.0f} s before you start again (game.kick_cooldown_s)",
                    until - now,
                )
        if limited:
            held = sum(1 for seat in self._by_token.values() if seat.address == key)
            if held >= self.rules.max_per_address:
                return Refusal(
                    f"this address already holds {held} robot(s): at most "
                    f"{self.rules.max_per_address} per address (game.max_seats_per_address)"
                )
        return None

    def claim(
        self, robots: Iterable[str], free: Callable[[str], bool], address: str = "?"
    ) -> Seat | None:
        """Bind the first robot of `robots` that is neither claimed nor reserved and for which
        `free(robot)` holds to a browser at `address`; None if none (`refusal` first)."""
        for robot in robots:
            if robot in self._by_robot or robot in self._reserved or not free(robot):
                continue
            now = self._clock()
            seat = Seat(
                token=secrets.token_urlsafe(32),
                player=f"p-{secrets.token_hex(4)}",
                robot=robot,
                claimed_at=now,
                address=address_key(address),
                since=time.time(),
                left_at=now,  # not connected yet: the grace period runs from now
                unready_since=now,
            )
            self._by_token[seat.token] = seat
            self._by_robot[robot] = seat
            self._by_player[seat.player] = seat
            _LOGGER.info("player %s claimed robot %s from %s", seat.player, robot, seat.address)
            return seat
        return None

    def release(self, seat: Seat, reason: ReleaseReason) -> bool:
        """Free the seat's robot and tell the listeners why; False if it was already free."""
        if self._by_token.get(seat.token) is not seat:
            return False
        del self._by_token[seat.token]
        del self._by_robot[seat.robot]
        del self._by_player[seat.player]
        _LOGGER.info("player %s released robot %s (%s)", seat.player, seat.robot, reason)
        if reason in COOLING_REASONS:
            self._cool(seat)
        for listener in tuple(self._listeners):
            try:
                listener(seat, reason)
            except Exception:
                _LOGGER.exception("seat release listener failed")
        return True

    def reserve(self, robots: Iterable[str], why: str) -> None:
        """Keep `robots` from players while `why` (e.g. "in a mission run") goes on."""
        for robot in robots:
            self._reserved[robot] = why
            _LOGGER.info("robot %s reserved: %s", robot, why)

    def unreserve(self, robots: Iterable[str]) -> None:
        """Players may claim `robots` again."""
        for robot in robots:
            if self._reserved.pop(robot, None) is not None:
                _LOGGER.info("robot %s no longer reserved", robot)

    def reserved(self) -> dict[str, str]:
        """Every reserved robot with the reason."""
        return dict(self._reserved)

    def on_release(self, listener: ReleaseListener) -> Unsubscribe:
        """Call `listener(seat, reason)` whenever a seat is released; returns the unsubscribe."""
        self._listeners.append(listener)

        def unsubscribe() -> None:
            """Stop listening; a second call does nothing."""
            if listener in self._listeners:
                self._listeners.remove(listener)

        return unsubscribe

    def attach(self, seat: Seat, sid: str) -> None:
        """A `/game` connection of the seat's browser opened."""
        seat.sids.add(sid)
        seat.left_at = None

    def detach(self, seat: Seat, sid: str) -> None:
        """A `/game` connection closed; with none left the grace period starts."""
        seat.sids.discard(sid)
        if not seat.sids and seat.left_at is None:
            seat.left_at = self._clock()

    def _cool(self, seat: Seat) -> None:
        """A kicked (or never ready) seat's browser, and its address unless it is the machine's
        own, wait before they claim again."""
        until = self._clock() + self.rules.kick_cooldown_s
        for who in (seat.token, seat.address):
            if who == seat.address and who in UNLIMITED_ADDRESSES:
                continue
            self._cooling.pop(who, None)
            self._cooling[who] = until
        while len(self._cooling) > MAX_COOLING:
            self._cooling.popitem(last=False)

    def mark_ready(self, seat: Seat) -> None:
        """The seat's player said ready: the seat is held by someone playing."""
        seat.ready = True

    def expire(self, lobby_open: bool = True) -> list[Seat]:
        """Release every seat whose browser has been gone longer than the grace period ("left"),
        and every seat whose player has not said ready within the rules' time while the lobby
        was open ("not_ready"); while a game runs (`lobby_open` false) that clock waits."""
        now = self._clock()
        gone = [s for s in self if s.left_at is not None and now - s.left_at > self.grace_s]
        for seat in gone:
            self.release(seat, ReleaseReason.LEFT)
        idle: list[Seat] = []
        for seat in self:
            if seat.ready:
                continue
            if not lobby_open:
                seat.unready_since = now
            elif now - seat.unready_since > self.rules.ready_timeout_s:
                idle.append(seat)
        for seat in idle:
            self.release(seat, ReleaseReason.NOT_READY)
        return gone + idle

    def finish(self, player: str, result: GameResult) -> None:
        """Remember that `player`'s session finished the game `result` (before its seat goes)."""
        seat = self._by_player.get(player)
        if seat is None:
            return
        self._finished[seat.token] = Finished(player, result)
        self._finished.move_to_end(seat.token)
        while len(self._finished) > MAX_FINISHED:
            self._finished.popitem(last=False)

    def finished(self, token: object) -> Finished | None:
        """The last game the session of `token` finished, or None."""
        return self._finished.get(token) if isinstance(token, str) else None

    def forget_finished(self, token: object) -> None:
        """The session is done with its last finished game (it declined the board)."""
        if isinstance(token, str):
            self._finished.pop(token, None)

    def registered(self, game_id: str) -> bool:
        """Whether the game already has its nickname."""
        return game_id in self._registered

    def mark_registered(self, game_id: str) -> bool:
        """Take the game's one nickname slot; False when it was already taken."""
        if game_id in self._registered:
            return False
        self._registered.add(game_id)
        return True
