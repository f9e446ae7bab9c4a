"""arena.toml validation: the example loads; every error class names file, key path and reason."""

from __future__ import annotations

import dataclasses
import textwrap
from pathlib import Path

import pytest

from arena.config import ConfigError, load_config
from arena.vision.sources import source_for_camera

REPO = Path(__file__).resolve().parent.parent

ROBOT = """
[[robots]]
name = "{name}"
marker_id = {marker_id}
marker_size_m = 0.11
marker_height_m = 0.10
wheel_radius_m = 0.0275
wheel_distance_m = 0.114
"""


# Seed 002's arena: four corner markers spanning 0.889 x 0.508 m.
CORNERS = """
[world]
frame = "corner_markers"
corner_markers = { bottom_left = 31, bottom_right = 32, top_left = 9, top_right = 20 }
corner_marker_size_m = 0.046
width_m = 0.889
height_m = 0.508
"""


def write(tmp_path: Path, text: str) -> Path:
    """Write an arena.toml with `text` into tmp_path."""
    path = tmp_path / "arena.toml"
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def error_of(tmp_path: Path, text: str) -> str:
    """The ConfigError message for a config made of `text`."""
    with pytest.raises(ConfigError) as info:
        load_config(write(tmp_path, text))
    return str(info.value)


def test_example_config_loads_the_seed_arena() -> None:
    config = load_config(REPO / "examples" / "arena.toml")
    assert config.dictionary == "DICT_4X4_1000"
    assert config.world.frame == "origin_marker" and config.world.origin_marker == 10
    assert [c.name for c in config.cameras] == ["top"]
    assert [r.name for r in config.robots] == ["ide1202", "ide1203"]
    assert [r.agent_id for r in config.robots] == [1, 2]
    assert config.robots[0].camera_offset_m.forward == pytest.approx(0.075)
    assert config.cameras[0].calibration.is_file()
    # Copying it gives a game.
    assert config.game is not None and config.game.bounds_m == (-1.0, -0.6, 1.0, 0.6)
    assert [o.type for o in config.game.obstacles] == ["box"]


def test_defaults_for_an_empty_file(tmp_path: Path) -> None:
    config = load_config(write(tmp_path, ""))
    assert config.server.port == 8080 and config.server.host == "127.0.0.1"
    assert config.gateway.main_port == 18080
    assert (config.gateway.pool_first, config.gateway.pool_last) == (18081, 18090)
    assert config.robots == () and config.cameras == ()


def test_corner_markers_frame(tmp_path: Path) -> None:
    config = load_config(
        write(
            tmp_path,
            '[markers]\ndictionary = "DICT_4X4_50"\n' + CORNERS,
        )
    )
    assert config.world.floor_marker_ids() == (31, 32, 9, 20)
    assert config.world.width_m == pytest.approx(0.889)


def test_duplicate_marker_id_names_both_robots(tmp_path: Path) -> None:
    text = ROBOT.format(name="ide1202", marker_id=4) + ROBOT.format(name="ide1203", marker_id=4)
    assert error_of(tmp_path, text) == (
        "arena.toml: robots[1].marker_id: 4 is already used by robots[0] (ide1202)"
    )


def test_duplicate_robot_name(tmp_path: Path) -> None:
    text = ROBOT.format(name="a", marker_id=4) + ROBOT.format(name="a", marker_id=5)
    assert (
        error_of(tmp_path, text) == "arena.toml: robots[1].name: 'a' is already used by robots[0]"
    )


def test_robot_marker_clashing_with_floor_marker(tmp_path: Path) -> None:
    message = error_of(tmp_path, ROBOT.format(name="a", marker_id=10))
    assert (
        message
        == "arena.toml: robots[0].marker_id: 10 is already used by the world floor marker 10"
    )


def test_duplicate_corner_marker(tmp_path: Path) -> None:
    message = error_of(
        tmp_path,
        """
        [world]
        frame = "corner_markers"
        corner_markers = { bottom_left = 31, bottom_right = 31, top_left = 9, top_right = 20 }
        corner_marker_size_m = 0.046
        width_m = 0.889
        height_m = 0.508
        """,
    )
    assert message.startswith("arena.toml: world.corner_markers.bottom_right: 31 is already used")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (
            "[markers]\ncolour = 1\n",
            "arena.toml: markers.colour: unknown key (allowed: dictionary)",
        ),
        ("bogus = 1\n", "arena.toml: bogus: unknown key"),
        ("[server]\nport = '8080'\n", "arena.toml: server.port: must be an integer, not a string"),
        ("[server]\nport = true\n", "arena.toml: server.port: must be an integer, not a boolean"),
        ("[world]\norigin_marker_size_m = 'big'\n", "must be a number, not a string"),
        ("markers = 3\n", "arena.toml: markers: must be a table, not an integer"),
        ("robots = 3\n", "arena.toml: robots: must be an array of tables ([[robots]])"),
        (
            "[markers]\ndictionary = 'DICT_9X9'\n",
            "arena.toml: markers.dictionary: 'DICT_9X9' is not a marker dictionary",
        ),
        (
            "[markers]\ndictionary = 'DICT_3X3_5000'\n",
            "arena.toml: markers.dictionary: 'DICT_3X3_5000': 5000 markers is outside 1..1000",
        ),
        (
            "[markers]\ndictionary = 'DICT_3X3_32'\n[world]\norigin_marker = 32\n",
            "arena.toml: world.origin_marker: 32 is outside 0..31",
        ),
        (
            "[world]\norigin_marker = 1000\n",
            "arena.toml: world.origin_marker: 1000 is outside 0..999",
        ),
        (
            "[markers]\ndictionary = 'ARENA_3X3_32'\n[world]\norigin_marker = 32\n",
            "arena.toml: world.origin_marker: 32 is outside 0..31",
        ),
        ("[world]\norigin_marker_size_m = 0\n", "world.origin_marker_size_m: 0 must be positive"),
        ("[world]\norigin_marker_size_m = -0.1\n", "-0.1 must be positive"),
        ("[world]\norigin_marker_size_m = nan\n", "nan is not a finite number"),
        ("[world]\norigin_marker_size_m = 1" + "0" * 400 + "\n", " is not a finite number"),
        ("[world]\nframe = 'corner_markers'\n", "arena.toml: world.corner_markers: is required"),
        ("[gateway]\nmain_port = 80\n", "arena.toml: gateway.main_port: 80 is outside 1024..65535"),
        (
            "[gateway]\npool_ports = [18070, 18085]\n",
            "arena.toml: gateway.pool_ports: 18070-18085 overlaps main_port 18080",
        ),
        ("[gateway]\npool_ports = [1000, 1010]\n", "must be an ascending range within 1024-65535"),
        (
            "[gateway]\npool_ports = [18090, 18081]\n",
            "must be an ascending range within 1024-65535",
        ),
        (
            "[gateway]\npool_ports = [18081, 70000]\n",
            "must be an ascending range within 1024-65535",
        ),
        ("[gateway]\npool_ports = 18081\n", "must be [first, last], two integer ports"),
        ("[server]\nlog_level = 'LOUD'\n", "server.log_level: 'LOUD' is not one of"),
        (
            "[gateway]\nheartbeat_s = 1.0\nlink_timeout_s = 0.8\n",
            "arena.toml: gateway.link_timeout_s: 0.8 must exceed heartbeat_s 1",
        ),
        ("[[robots]]\nname = 'a'\n", "arena.toml: robots[0].marker_id: is required"),
        (
            ROBOT.format(name="a", marker_id=4) + "udp_pose = 'nowhere'\n",
            "arena.toml: robots[0].udp_pose: 'nowhere' is not host:port",
        ),
        (
            ROBOT.format(name="a", marker_id=4).replace("0.0275", "0"),
            "arena.toml: robots[0].wheel_radius_m: 0 must be positive",
        ),
        ("[[cameras]]\nname = 'top'\n", "arena.toml: cameras[0].source: is required"),
    ],
)
def test_error_classes(tmp_path: Path, text: str, expected: str) -> None:
    assert expected in error_of(tmp_path, text)


def test_missing_calibration_file(tmp_path: Path) -> None:
    message = error_of(
        tmp_path, "[[cameras]]\nname = 'top'\nsource = '0'\ncalibration = 'calib/none.yaml'\n"
    )
    assert message == (
        f"arena.toml: cameras[0].calibration: calibration file {tmp_path}/calib/none.yaml"
        " does not exist"
    )


def test_unreadable_calibration_file(tmp_path: Path) -> None:
    (tmp_path / "bad.yaml").write_text("just some text\n")
    message = error_of(
        tmp_path, "[[cameras]]\nname = 'top'\nsource = '0'\ncalibration = 'bad.yaml'\n"
    )
    assert message.endswith("bad.yaml is not OpenCV FileStorage YAML"), message
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    message = error_of(
        tmp_path, "[[cameras]]\nname = 'top'\nsource = '0'\ncalibration = 'bad.npz'\n"
    )
    assert "bad.npz is not a readable .npz archive" in message


def test_not_toml_and_missing_file(tmp_path: Path) -> None:
    assert error_of(tmp_path, "[server\n").startswith(f"{tmp_path}/arena.toml: not valid TOML:")
    with pytest.raises(ConfigError, match="file not found"):
        load_config(tmp_path / "absent.toml")


def test_paths_are_relative_to_the_config_file_and_normalised(tmp_path: Path) -> None:
    folder = tmp_path / "conf"
    folder.mkdir()
    (folder / "arena.toml").write_text("[server]\ndata_dir = '../data'\n")
    config = load_config(folder / "arena.toml")
    # Normalised, because the embedded cluster is matched against /proc by this exact path.
    assert config.server.data_dir == (tmp_path / "data").resolve()
    assert ".." not in config.server.data_dir.parts


def test_camera_loop_flag(tmp_path: Path) -> None:
    config = load_config(write(tmp_path, "[[cameras]]\nname = 'top'\nsource = 'f'\nloop = true\n"))
    assert config.cameras[0].loop is True
    message = error_of(tmp_path, "[[cameras]]\nname = 'top'\nsource = 'f'\nloop = 'yes'\n")
    assert message == "arena.toml: cameras[0].loop: must be true or false, not a string"


def test_camera_latency_reaches_its_source_and_is_bounded(tmp_path: Path) -> None:
    camera = "[[cameras]]\nname = 'top'\nsource = 'http://127.0.0.1:9/video'\n"
    plain, late = (
        load_config(write(tmp_path, camera + extra)).cameras[0]
        for extra in ("", "latency_s = 0.12\n")
    )
    assert (plain.latency_s, late.latency_s) == (0.0, 0.12)
    assert source_for_camera(late).latency_s == 0.12  # type: ignore[attr-defined]
    assert source_for_camera(dataclasses.replace(late, source="0")).latency_s == 0.12  # type: ignore[attr-defined]
    for value, reason in (
        ("-0.01", "cameras[0].latency_s: -0.01 must be >= 0"),
        ("0.6", "cameras[0].latency_s: 0.6 s is not a live camera's latency (at most 0.5 s)"),
        ("'slow'", "cameras[0].latency_s: must be a number"),
        ("nan", "cameras[0].latency_s: nan is not a finite number"),
    ):
        assert reason in error_of(tmp_path, f"{camera}latency_s = {value}\n")


def test_http_port_must_not_clash_with_the_robot_gateway(tmp_path: Path) -> None:
    assert error_of(tmp_path, "[server]\nport = 18080\n") == (
        "arena.toml: server.port: 18080 is also gateway.main_port"
    )
    assert error_of(tmp_path, "[server]\nport = 18085\n") == (
        "arena.toml: server.port: 18085 is inside gateway.pool_ports 18081-18090"
    )


def test_robot_camera_mount_pitch_and_latency(tmp_path: Path) -> None:
    text = ROBOT.format(name="r1", marker_id=4) + textwrap.dedent("""
        camera_offset_m = { forward = 0.075, right = -0.05, up = -0.055 }
        camera_pitch_rad = -0.1
        camera_latency_s = 0.18
        """)
    robot = load_config(write(tmp_path, text)).robots[0]
    assert robot.camera_latency_s == pytest.approx(0.18)
    mount = robot.camera_mount()
    assert (mount.forward, mount.right, mount.pitch) == (0.075, -0.05, -0.1)
    assert mount.height == pytest.approx(0.045)  # `up` counts from the 0.10 m marker
    plain = load_config(write(tmp_path, ROBOT.format(name="r1", marker_id=4))).robots[0]
    assert (plain.camera_pitch_rad, plain.camera_latency_s) == (0.0, 0.1)
    assert plain.camera_mount().height == pytest.approx(0.10)


@pytest.mark.parametrize(
    ("line", "reason"),
    [
        (
            "camera_pitch_rad = 1.6",
            "robots[0].camera_pitch_rad: 1.6 rad: the camera must look ahead",
        ),
        ("camera_latency_s = -0.1", "robots[0].camera_latency_s: -0.1 must be >= 0"),
        ("camera_latency_s = 9", "robots[0].camera_latency_s: 9 s is not a camera latency"),
        ('camera_latency_s = "fast"', "robots[0].camera_latency_s: must be a number"),
    ],
)
def test_bad_robot_camera_pitch_or_latency(tmp_path: Path, line: str, reason: str) -> None:
    assert reason in error_of(tmp_path, ROBOT.format(name="r1", marker_id=4) + line + "\n")


def test_missions_keys_are_validated(tmp_path):
    from arena.config import ConfigError, parse_config

    path = tmp_path / "arena.toml"
    ok = parse_config({"missions": {"area_m": [0, 0, 2, 1.5], "paper_m": [0.2, 0.2, 1, 1]}}, path)
    assert ok.missions.area_m == (0.0, 0.0, 2.0, 1.5) and ok.missions.safety_distance_m == 0.2
    for bad, reason in [
        ({"area_m": [0, 0, 2]}, "missions.area_m: must be an array of 4 finite numbers"),
        ({"area_m": [2, 0, 1, 1]}, "needs x0 < x1"),
        (
            {"area_m": [0, 0, 1, 1], "paper_m": [0, 0, 2, 1]},
            "missions.paper_m: [0.0, 0.0, 2.0, 1.0] is not inside",
        ),
        ({"control_hz": 500}, "missions.control_hz: 500 is outside 2..100"),
        ({"command_latency_s": 3}, "missions.command_latency_s: 3 s is more than 1 s"),
        ({"speed_m_s": 0}, "missions.speed_m_s: 0 must be positive"),
    ]:
        with pytest.raises(ConfigError) as caught:
            parse_config({"missions": bad}, path)
        assert reason in str(caught.value)
