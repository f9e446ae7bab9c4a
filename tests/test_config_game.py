"""The [game] table: bounds, obstacles and rule numbers; errors name the file, key and reason."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from arena.config import ConfigError, GameConfig, ObstacleConfig, load_config
from arena.game import Bounds, GameSettings, Obstacle, settings_from_config

CORNERS = """
[world]
frame = "corner_markers"
corner_markers = { bottom_left = 31, bottom_right = 32, top_left = 9, top_right = 20 }
corner_marker_size_m = 0.046
width_m = 2.0
height_m = 1.5
"""

GAME = """
[game]
bounds_m = { x_min = -1.0, y_min = -0.5, x_max = 2.0, y_max = 1.5 }
spawn_min_distance_m = 0.6
tick_hz = 20
lives = 5
difficulty = "hard"
countdown_s = 12

[[game.obstacles]]
type = "box"
position = [0.5, 0.5]
size = [0.4, 0.2]
height = 0.25

[[game.obstacles]]
type = "cylinder"
position = [1.2, 0.0]
size = 0.3
"""


def _load(tmp_path: Path, text: str) -> GameConfig | None:
    path = tmp_path / "arena.toml"
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return load_config(path).game


def _error(tmp_path: Path, text: str) -> str:
    with pytest.raises(ConfigError) as info:
        _load(tmp_path, text)
    return str(info.value)


def test_a_game_table_becomes_the_rules_settings(tmp_path: Path) -> None:
    game = _load(tmp_path, GAME)
    assert game is not None
    assert game.bounds_m == (-1.0, -0.5, 2.0, 1.5)
    assert game.obstacles == (
        ObstacleConfig(type="box", position=(0.5, 0.5), size=(0.4, 0.2), height=0.25),
        ObstacleConfig(type="cylinder", position=(1.2, 0.0), size=(0.3, 0.3), height=0.3),
    )
    settings = settings_from_config(game)
    assert settings.bounds == Bounds(-1.0, -0.5, 2.0, 1.5)
    assert settings.obstacles == (
        Obstacle.box(0.5, 0.5, 0.4, 0.2, 0.25),
        Obstacle.cylinder(1.2, 0.0, 0.3),
    )
    assert (settings.spawn_min_distance_m, settings.tick_hz, settings.lives) == (0.6, 20.0, 5)
    assert settings.difficulty == "hard" and settings.countdown_s == 12.0


def test_config_defaults_are_the_rules_defaults(tmp_path: Path) -> None:
    game = _load(tmp_path, "[game]\nbounds_m = { x_min = 0, y_min = 0, x_max = 3, y_max = 2 }\n")
    assert game is not None
    assert settings_from_config(game) == GameSettings(bounds=Bounds(0.0, 0.0, 3.0, 2.0))


def test_bounds_come_from_the_corner_markers_unless_given(tmp_path: Path) -> None:
    game = _load(tmp_path, CORNERS)
    assert game is not None and game.bounds_m == (0.0, 0.0, 2.0, 1.5)
    game = _load(tmp_path, CORNERS + GAME)
    assert game is not None and game.bounds_m == (-1.0, -0.5, 2.0, 1.5)
    assert _load(tmp_path, "") is None  # origin marker and no [game]: no game


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[game]\n", 'arena.toml: game.bounds_m: is required with world.frame = "origin_marker"'),
        (
            "[game]\nbounds_m = { x_min = 1, y_min = 0, x_max = 1, y_max = 2 }\n",
            "arena.toml: game.bounds_m.x_max: 1 must exceed x_min 1",
        ),
        (
            "[game]\nbounds_m = { x_min = 0, y_min = 0, x_max = 2 }\n",
            "arena.toml: game.bounds_m.y_max: is required",
        ),
        (
            "[game]\nbounds_m = { x_min = 0, y_min = 0, x_max = 2, y_max = 2, z = 1 }\n",
            "arena.toml: game.bounds_m.z: unknown key",
        ),
        (CORNERS + "[game]\ntick_hz = 0\n", "arena.toml: game.tick_hz: 0 must be >= 1"),
        (CORNERS + "[game]\nlives = 0\n", "arena.toml: game.lives: 0 is outside 1..99"),
        (
            CORNERS + "[game]\nmax_players = 11\n",
            "arena.toml: game.max_players: 11 is outside 1..10",
        ),
        (
            CORNERS + "[game]\nspawn_min_distance_m = -1\n",
            "arena.toml: game.spawn_min_distance_m: -1 must be positive",
        ),
        (
            CORNERS + '[game]\ndifficulty = "brutal"\n',
            "arena.toml: game.difficulty: 'brutal' is not one of easy, normal, hard",
        ),
        (CORNERS + "[game]\nzombies = 3\n", "arena.toml: game.zombies: unknown key"),
        (
            CORNERS + '[[game.obstacles]]\ntype = "pyramid"\nposition = [1, 1]\nsize = 1\n',
            "arena.toml: game.obstacles[0].type: 'pyramid' is not one of box, cylinder",
        ),
        (
            CORNERS + '[[game.obstacles]]\ntype = "box"\nposition = [1]\nsize = [1, 1]\n',
            "arena.toml: game.obstacles[0].position: must be an array of 2 finite numbers",
        ),
        (
            CORNERS + '[[game.obstacles]]\ntype = "box"\nposition = [5, 1]\nsize = [1, 1]\n',
            "arena.toml: game.obstacles[0].position: (5, 1) is outside game.bounds_m",
        ),
        (
            CORNERS + '[[game.obstacles]]\ntype = "box"\nposition = [1, 1]\nsize = [0, 1]\n',
            "arena.toml: game.obstacles[0].size: both sides must be positive",
        ),
        (
            CORNERS + '[[game.obstacles]]\ntype = "cylinder"\nposition = [1, 1]\nsize = [1, 1]\n',
            "arena.toml: game.obstacles[0].size: must be a number, not an array",
        ),
        (
            CORNERS
            + '[[game.obstacles]]\ntype = "box"\nposition = [1, 1]\nsize = [1, 1]\nheight = 0\n',
            "arena.toml: game.obstacles[0].height: 0 must be positive",
        ),
    ],
)
def test_bad_game_tables_name_the_key_and_the_reason(
    tmp_path: Path, text: str, message: str
) -> None:
    assert _error(tmp_path, text).startswith(message)


CAMERA_FRAME = """
[world]
frame = "camera"

[[robots]]
name = "ide1202"
marker_id = 4
marker_size_m = 0.11
marker_height_m = 0.10
wheel_radius_m = 0.0275
wheel_distance_m = 0.114
"""


def test_the_camera_frame_plays_on_the_footprint_unless_bounds_are_given(tmp_path: Path) -> None:
    """world.frame "camera": a game without a [game] table, its bounds the camera's footprint
    (provisional until the camera has found the floor); bounds_m, when given, stay."""
    game = _load(tmp_path, CAMERA_FRAME)
    assert game is not None and game.bounds_from_camera
    obstacles = "[game]\n[[game.obstacles]]\ntype = 'cylinder'\nposition = [5.0, 5.0]\nsize = 0.3\n"
    game = _load(tmp_path, CAMERA_FRAME + obstacles)
    assert game is not None and game.bounds_from_camera and len(game.obstacles) == 1
    given = "[game]\nbounds_m = { x_min = -1.0, y_min = -0.5, x_max = 1.0, y_max = 0.5 }\n"
    game = _load(tmp_path, CAMERA_FRAME + given)
    assert game is not None and not game.bounds_from_camera
    assert game.bounds_m == (-1.0, -0.5, 1.0, 0.5)
    world = load_config(tmp_path / "arena.toml").world
    assert world.frame == "camera" and world.floor_marker_ids() == ()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            CAMERA_FRAME.replace('frame = "camera"', 'frame = "camera"\norigin_marker = 10'),
            'arena.toml: world.origin_marker: is not used with world.frame = "camera"',
        ),
        (
            '[world]\nframe = "camera"\n',
            'arena.toml: world.frame: "camera" finds the floor from the robots\' markers',
        ),
        (
            CAMERA_FRAME + "[[cameras]]\nname = 'a'\nsource = '0'\n[[cameras]]\nname = 'b'\n"
            "source = '1'\n",
            'arena.toml: world.frame: "camera" is the frame of one camera, and 2 are configured',
        ),
    ],
)
def test_camera_frame_errors_name_the_key(tmp_path: Path, text: str, message: str) -> None:
    """Keys of the other frames, no robot to find the floor with, two cameras."""
    assert message in _error(tmp_path, text)
