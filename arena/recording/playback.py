"""Where a replay is in its recording: a position that runs at a speed, pauses and seeks."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0)


@dataclass(frozen=True)
class PlaybackState:
    """What the console shows: the position and length (s from the recording's start)."""

    position_s: float
    duration_s: float
    speed: float
    paused: bool


class PlaybackClock:
    """The recording's time as a function of the monotonic clock, for one replay."""

    def __init__(
        self, duration_s: float, speed: float, clock: Callable[[], float], paused: bool = False
    ) -> None:
        if speed not in SPEEDS:
            raise ValueError(f"speed must be one of {', '.join(f'{s:g}' for s in SPEEDS)}")
        self.duration_s = duration_s
        self._clock = clock
        self._speed = speed
        self._paused = paused
        self._base_position = 0.0
        self._base_time = clock()

    def position(self) -> float:
        """Seconds into the recording now (held at the end)."""
        if self._paused:
            return self._base_position
        moved = (self._clock() - self._base_time) * self._speed
        return min(self.duration_s, self._base_position + moved)

    def state(self) -> PlaybackState:
        """Position, length, speed and pause as one value."""
        return PlaybackState(self.position(), self.duration_s, self._speed, self._paused)

    def wall_delay(self, position_s: float) -> float | None:
        """Seconds from now until the replay reaches `position_s` (None: paused before it)."""
        if self._paused:
            return 0.0 if position_s <= self._base_position else None
        return max(0.0, (position_s - self.position()) / self._speed)

    def set(
        self, speed: float | None = None, paused: bool | None = None, seek_s: float | None = None
    ) -> float:
        """Change what is given; the position carries on from where it is now (returned)."""
        if speed is not None and speed not in SPEEDS:
            raise ValueError(f"speed must be one of {', '.join(f'{s:g}' for s in SPEEDS)}")
        position = self.position() if seek_s is None else min(max(seek_s, 0.0), self.duration_s)
        self._base_position, self._base_time = position, self._clock()
        if speed is not None:
            self._speed = speed
        if paused is not None:
            self._paused = paused
        return position
