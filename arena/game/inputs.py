"""What the game loop feeds into one tick: robot poses and links, player buttons, joins, leaves."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from arena.model.types import Pose2D


@dataclass(frozen=True, slots=True)
class Join:
    """A player asking to join the lobby with the robot bound to their session."""

    player: str
    robot: str
    camera_forward_m: float = 0.0  # the robot's camera relative to its marker centre
    camera_right_m: float = 0.0
    max_wheel_rad_s: float = 20.0

    def __post_init__(self) -> None:
        """Refuse what the rules cannot use."""
        if not (self.player and self.robot):
            raise ValueError("a join needs a player and a robot")
        offsets = (self.camera_forward_m, self.camera_right_m)
        if not all(math.isfinite(v) for v in offsets):
            raise ValueError("camera offsets must be finite")
        if not (math.isfinite(self.max_wheel_rad_s) and self.max_wheel_rad_s > 0):
            raise ValueError("max_wheel_rad_s must be a positive number")


@dataclass(frozen=True, slots=True)
class PlayerInput:
    """One player's state for this tick. `pose` is the tracked marker pose (None if unknown)."""

    pose: Pose2D | None
    link_up: bool = True
    stale: bool = False
    present: bool = True  # the player's browser is connected
    fire: bool = False  # held: fires whenever the cooldown allows
    ready: bool = False


@dataclass(frozen=True, slots=True)
class Inputs:
    """Everything from outside for one tick.

    A player without an entry in `players` keeps their presence but is frozen ("no_input").
    """

    players: Mapping[str, PlayerInput] = field(default_factory=dict)
    joins: tuple[Join, ...] = ()
    leaves: tuple[str, ...] = ()  # players who quit
    kicks: tuple[str, ...] = ()  # players the operator removed
    start: bool = False  # the operator starts now, ready or not
