"""What a simulated robot's own camera can see, as plain data: bounds, floor markers, landmarks.

The landmarks are painted at fixed floor points so that tests (and the browser test of the
player page) know exactly where they must appear in a rendered first-person frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from arena.config import ArenaConfig
from arena.game.settings import Bounds
from arena.model.fpv import CameraMount, Intrinsics
from arena.model.types import Pose2D
from arena.sim.overhead.scene import FloorMarker


@dataclass(frozen=True, slots=True)
class Landmark:
    """A bright shape painted on the floor: a disc of `size` diameter, or a cross `size` wide."""

    name: str
    x: float
    y: float
    shape: str  # "disc" or "cross"
    size: float
    colour: tuple[int, int, int]  # BGR

    def __post_init__(self) -> None:
        """Only the two shapes exist."""
        if self.shape not in ("disc", "cross") or not self.size > 0:
            raise ValueError(f"a landmark is a disc or a cross of positive size: {self}")

    def outlines(self, points: int = 96) -> list[np.ndarray]:
        """The shape as convex floor polygons (N, 2) in world metres: one disc or two bars."""
        half = self.size / 2
        if self.shape == "disc":
            angles = np.linspace(0.0, 2 * math.pi, points, endpoint=False)
            return [
                np.column_stack([self.x + half * np.cos(angles), self.y + half * np.sin(angles)])
            ]
        arm = half / 4  # bars a quarter of the cross's width thick
        side = np.linspace(0.0, 1.0, max(2, points // 4), endpoint=False)[:, None]
        bars = []
        for dx, dy in ((half, arm), (arm, half)):
            corners = np.array([[-dx, -dy], [dx, -dy], [dx, dy], [-dx, dy]])
            corners += np.array([self.x, self.y])
            # Edges subdivided: a straight floor edge is curved in a distorted image.
            edges = [
                a + side * (b - a) for a, b in zip(corners, np.roll(corners, -1, 0), strict=True)
            ]
            bars.append(np.vstack(edges))
        return bars


@dataclass(frozen=True, slots=True)
class RobotBox:
    """Another robot as the first-person camera sees it: a box centred under its marker."""

    pose: Pose2D
    length: float = 0.15
    width: float = 0.15
    height: float = 0.10
    colour: tuple[int, int, int] = (120, 80, 50)  # BGR, a muted blue


@dataclass(frozen=True)
class FpvWorld:
    """The static floor every robot camera looks at."""

    bounds: Bounds
    floor_markers: tuple[FloorMarker, ...] = ()
    landmarks: tuple[Landmark, ...] = ()
    dictionary: str = "DICT_4X4_1000"
    grid_m: float = 0.25
    tape_m: float = 0.03  # width of the tape along the bounds
    margin_m: float = 1.0  # floor painted beyond the bounds
    seed: int = 1010
    px_per_m: float = field(default=400.0)


DEMO_BOUNDS = Bounds(-1.2, -0.75, 1.2, 0.75)

# Saturated colours that the grey floor, the white tape and the robots never show.
RED, GREEN, BLUE = (30, 30, 220), (40, 190, 40), (220, 90, 20)
MAGENTA, YELLOW, CYAN = (200, 40, 200), (20, 220, 235), (210, 200, 20)

DEMO_LANDMARKS = (
    Landmark("red-disc", 0.6, 0.0, "disc", 0.08, RED),
    Landmark("green-cross", -0.6, 0.0, "cross", 0.12, GREEN),
    Landmark("blue-disc", 0.0, -0.45, "disc", 0.08, BLUE),
    Landmark("magenta-cross", 0.9, 0.5, "cross", 0.12, MAGENTA),
    Landmark("yellow-disc", -0.9, -0.5, "disc", 0.08, YELLOW),
    Landmark("cyan-cross", 0.9, -0.5, "cross", 0.12, CYAN),
)

DEMO_WORLD = FpvWorld(
    DEMO_BOUNDS, floor_markers=(FloorMarker(10, 0.0, 0.0, 0.15),), landmarks=DEMO_LANDMARKS
)

# A plausible phone camera at 640x480 (about 63° wide) with mild distortion, and a typical
# mount: 7.5 cm ahead of the marker, 5 cm to its left, 5.5 cm below it (0.10 m up).
DEFAULT_INTRINSICS = Intrinsics(
    520.0, 520.0, 321.3, 238.6, 640, 480, k1=0.09, k2=-0.21, p1=0.0006, p2=-0.0004, k3=0.11
)
DEFAULT_MOUNT = CameraMount.on_robot(forward=0.075, right=-0.05, up=-0.055, marker_height_m=0.10)
# How long after its capture a simulated phone's frame goes out (IpWebcamSim.live's latency_s):
# the robots' `camera_latency_s` in a simulated arena.
DEFAULT_LATENCY_S = 0.1


def world_from_config(
    config: ArenaConfig, landmarks: tuple[Landmark, ...] | None = None
) -> FpvWorld:
    """The floor of a configured arena: the game's bounds and the world's floor markers, with
    `landmarks` (by default those of DEMO_LANDMARKS that lie inside the bounds)."""
    if config.game is None:
        raise ValueError("a first-person world needs the arena's bounds: [game] bounds_m")
    bounds = Bounds(*config.game.bounds_m)
    world = config.world
    if world.frame == "corner_markers" and world.corner_markers is not None:
        s = world.corner_marker_size_m or 0.0
        w, h = world.width_m or 0.0, world.height_m or 0.0
        ids = world.corner_markers
        markers: tuple[FloorMarker, ...] = (
            FloorMarker(ids.bottom_left, s / 2, s / 2, s),
            FloorMarker(ids.bottom_right, w - s / 2, s / 2, s),
            FloorMarker(ids.top_left, s / 2, h - s / 2, s),
            FloorMarker(ids.top_right, w - s / 2, h - s / 2, s),
        )
    else:
        markers = (FloorMarker(world.origin_marker, 0.0, 0.0, world.origin_marker_size_m),)
    if landmarks is None:
        landmarks = tuple(
            lm
            for lm in DEMO_LANDMARKS
            if bounds.x_min < lm.x < bounds.x_max and bounds.y_min < lm.y < bounds.y_max
        )
    return FpvWorld(bounds, markers, landmarks, dictionary=config.dictionary)
