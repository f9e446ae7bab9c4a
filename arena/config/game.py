"""The [game] table: the playing field's bounds, virtual obstacles, and the rules' numbers."""

from __future__ import annotations

from arena.config.schema import Context, read_table
from arena.config.tables import Section, fail
from arena.config.types import GameConfig, WorldConfig


def parse_game(sec: Section, present: bool, world: WorldConfig, ctx: Context) -> GameConfig | None:
    """Parse [game]. Without the table a corner_markers arena still gets a game on its rectangle."""
    if not present and world.frame != "corner_markers":
        return None
    defaults: dict[str, object] = {}
    if world.width_m is not None and world.height_m is not None:
        defaults["bounds_m"] = (0.0, 0.0, world.width_m, world.height_m)
    elif "bounds_m" not in sec.data:
        fail(sec.key("bounds_m"), 'is required with world.frame = "origin_marker"')
    game = read_table(GameConfig, sec, ctx, defaults)
    x_min, y_min, x_max, y_max = game.bounds_m
    for obstacle, table in zip(game.obstacles, sec.table_list("obstacles"), strict=True):
        if not (x_min < obstacle.x < x_max and y_min < obstacle.y < y_max):
            fail(
                table.key("position"), f"({obstacle.x:g}, {obstacle.y:g}) is outside game.bounds_m"
            )
        is_pair = isinstance(table.data["size"], list)
        if obstacle.type == "cylinder" and is_pair:
            fail(table.key("size"), "must be a number, not an array (a cylinder's diameter)")
        if obstacle.type == "box" and not is_pair:
            fail(table.key("size"), "must be an array of 2 finite numbers (a box's sides)")
    return game
