"""The [game] table: the playing field's bounds, virtual obstacles, and the rules' numbers."""

from __future__ import annotations

from arena.config.tables import Section, fail
from arena.config.types import GameConfig, ObstacleConfig, WorldConfig

DIFFICULTIES = ("easy", "normal", "hard")
NUMBERS = (
    "spawn_min_distance_m",
    "invulnerable_s",
    "round_pause_s",
    "fire_cooldown_s",
    "bullet_speed_m_s",
    "bullet_range_m",
    "robot_radius_m",
    "jolt_wheel_rad_s",
    "jolt_s",
    "frozen_out_s",
    "away_out_s",
    "countdown_s",
)
"""Keys that take a positive number; their defaults are GameConfig's."""


def parse_game(root: Section, world: WorldConfig) -> GameConfig | None:
    """Parse [game]. Without the table a corner_markers arena still gets a game on its rectangle."""
    present = "game" in root.data
    sec = root.section("game")
    sec.only("bounds_m", "obstacles", "tick_hz", "lives", "difficulty", "max_players", *NUMBERS)
    if not present and world.frame != "corner_markers":
        return None
    bounds = _bounds(sec, world)
    defaults = GameConfig(bounds_m=bounds)
    numbers = {name: sec.positive(name, getattr(defaults, name)) for name in NUMBERS}
    return GameConfig(
        bounds_m=bounds,
        obstacles=tuple(_obstacle(o, bounds) for o in sec.table_list("obstacles")),
        tick_hz=sec.number("tick_hz", defaults.tick_hz, low=1.0),
        lives=sec.integer("lives", defaults.lives, low=1, high=99),
        difficulty=sec.choice("difficulty", DIFFICULTIES, defaults.difficulty),
        max_players=sec.integer("max_players", defaults.max_players, low=1, high=10),
        **numbers,
    )


def _bounds(sec: Section, world: WorldConfig) -> tuple[float, float, float, float]:
    """bounds_m = {x_min, y_min, x_max, y_max}; by default the corner_markers rectangle."""
    if "bounds_m" not in sec.data:
        if world.width_m is None or world.height_m is None:
            fail(sec.key("bounds_m"), 'is required with world.frame = "origin_marker"')
        return (0.0, 0.0, world.width_m, world.height_m)
    table = sec.section("bounds_m")
    table.only("x_min", "y_min", "x_max", "y_max")
    x_min, y_min, x_max, y_max = (table.number(k) for k in ("x_min", "y_min", "x_max", "y_max"))
    if x_max <= x_min:
        fail(table.key("x_max"), f"{x_max:g} must exceed x_min {x_min:g}")
    if y_max <= y_min:
        fail(table.key("y_max"), f"{y_max:g} must exceed y_min {y_min:g}")
    return (x_min, y_min, x_max, y_max)


def _obstacle(sec: Section, bounds: tuple[float, float, float, float]) -> ObstacleConfig:
    """One [[game.obstacles]]: a box (size = [x, y]) or a cylinder (size = its diameter)."""
    sec.only("type", "position", "size", "height")
    kind = sec.choice("type", ("box", "cylinder"))
    x, y = sec.numbers("position", 2)
    x_min, y_min, x_max, y_max = bounds
    if not (x_min < x < x_max and y_min < y < y_max):
        fail(sec.key("position"), f"({x:g}, {y:g}) is outside game.bounds_m")
    if kind == "box":
        size_x, size_y = sec.numbers("size", 2)
        if min(size_x, size_y) <= 0:
            fail(sec.key("size"), "both sides must be positive")
    else:
        size_x = size_y = sec.positive("size")
    return ObstacleConfig(kind, x, y, size_x, size_y, sec.positive("height", 0.3))
