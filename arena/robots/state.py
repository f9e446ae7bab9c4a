"""Value objects the robot layer hands to the rest of the server: link state, clock sync."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class LinkState:
    """A robot's link as the operator sees it (published on every change and every heartbeat)."""

    robot: str
    connected: bool
    port: int | None
    last_seen: float | None  # server monotonic clock, seconds
    rtt_ms: float | None
    messages: int  # lines received from the robot, over all its connections
    errors: int  # bad lines and protocol faults, over all its connections
    battery: float | None  # volts, when the robot reports it
    connects: int = 0  # successful pool-port handshakes so far
    clock_offset_s: float | None = None  # server clock minus robot clock (lowest seen delay)


class ClockSync:
    """Maps a robot's clock onto the server clock by the smallest observed one-way delay.

    offset = min(receive_time - robot_time); network jitter only ever adds delay, so the minimum
    is the best estimate. Old minima expire after `window_s` so clock drift is followed.
    """

    def __init__(self, window_s: float = 10.0) -> None:
        """Create an empty estimator whose minimum is renewed every `window_s` seconds."""
        self._window = window_s
        self._best: float | None = None
        self._best_at = 0.0
        self._candidate: float | None = None

    @property
    def offset(self) -> float | None:
        """The current offset estimate (server minus robot), or None before any sample."""
        return self._best

    def to_server(self, robot_t: float, received_at: float) -> float:
        """Record one sample and return `robot_t` on the server clock (never after receipt)."""
        delay = received_at - robot_t
        if self._candidate is None or delay < self._candidate:
            self._candidate = delay
        if self._best is None or delay < self._best:
            self._best, self._best_at = delay, received_at
        elif received_at - self._best_at > self._window:
            # Renew from the minimum of the last window, so a drifting clock is followed.
            self._best, self._best_at = self._candidate, received_at
            self._candidate = None
        return min(robot_t + self._best, received_at)
