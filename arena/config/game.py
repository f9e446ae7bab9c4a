"""The [game] table: the playing field's bounds, virtual obstacles, and the rules' numbers."""

from __future__ import annotations

import dataclasses

from arena.config.schema import Context, read_table
from arena.config.tables import Section, fail
from arena.config.types import GameConfig, WorldConfig

# With world.frame "camera" and no bounds_m the game is played on the camera's footprint on the
# floor, known once the camera has found the floor; until then, these.
CAMERA_PROVISIONAL_BOUNDS = (-1.0, -0.75, 1.0, 0.75)


def parse_game(sec: Section, present: bool, world: WorldConfig, ctx: Context) -> GameConfig | None:
    """Parse [game]. Without the table a corner_markers arena still gets a game on its rectangle,
    and a `camera` frame arena one on the camera's footprint."""
    if not present and world.frame not in ("corner_markers", "camera"):
        return None
    defaults: dict[str, object] = {}
    from_camera = world.frame == "camera" and "bounds_m" not in sec.data
    if world.width_m is not None and world.height_m is not None:
        defaults["bounds_m"] = (0.0, 0.0, world.width_m, world.height_m)
    elif from_camera:
        defaults["bounds_m"] = CAMERA_PROVISIONAL_BOUNDS
    elif "bounds_m" not in sec.data:
        fail(sec.key("bounds_m"), 'is required with world.frame = "origin_marker"')
    game = read_table(GameConfig, sec, ctx, defaults)
    if from_camera:
        game = dataclasses.replace(game, bounds_from_camera=True)
    x_min, y_min, x_max, y_max = game.bounds_m
    for obstacle, table in zip(game.obstacles, sec.table_list("obstacles"), strict=True):
        # Before the camera has seen the floor, nobody knows where its footprint will be.
        if not from_camera and not (x_min < obstacle.x < x_max and y_min < obstacle.y < y_max):
            fail(
                table.key("position"), f"({obstacle.x:g}, {obstacle.y:g}) is outside game.bounds_m"
            )
        is_pair = isinstance(table.data["size"], list)
        if obstacle.type == "cylinder" and is_pair:
            fail(table.key("size"), "must be a number, not an array (a cylinder's diameter)")
        if obstacle.type == "box" and not is_pair:
            fail(table.key("size"), "must be an array of 2 finite numbers (a box's sides)")
    return game
