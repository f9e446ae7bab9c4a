"""One rule for every setting: flag, then ARENA_* variable, then the file, then the default."""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

from arena.config import ConfigError, load_layered
from arena.config.layers import variables
from tests.serve_kit import ARENA, REPO, Server, free_port, get_json

FLAGS_UNSET = {"server.port": ("--port", None), "server.data_dir": ("--data-dir", None)}


def config_file(tmp_path: Path, text: str = "[server]\nport = 8090\n") -> Path:
    path = tmp_path / "arena.toml"
    path.write_text(text, encoding="utf-8")
    return path


def error_of(tmp_path: Path, environ: dict[str, str], flags: dict | None = None) -> str:
    with pytest.raises(ConfigError) as info:
        load_layered(str(config_file(tmp_path)), flags or {}, environ)
    return str(info.value)


def test_flag_then_variable_then_file_then_default(tmp_path: Path) -> None:
    path = str(config_file(tmp_path))
    env = {"ARENA_SERVER_PORT": "8091"}
    flag = {"server.port": ("--port", "8092")}
    assert load_layered(path, flag, env).server.port == 8092
    assert load_layered(path, FLAGS_UNSET, env).server.port == 8091
    assert load_layered(path, FLAGS_UNSET, {}).server.port == 8090
    assert load_layered(path, {}, {"ARENA_SERVER_PORT": ""}).server.port == 8090  # empty: unset
    assert load_layered(str(config_file(tmp_path, "")), {}, {}).server.port == 8080


def test_every_top_level_key_has_its_variable_with_the_key_s_type(tmp_path: Path) -> None:
    names = variables()
    assert names["server.port"] == "ARENA_SERVER_PORT"
    assert names["server.data_dir"] == "ARENA_DATA_DIR"
    assert names["operator.password"] == "ARENA_OPERATOR_PASSWORD"
    assert names["database.url"] == "ARENA_DATABASE_URL"
    assert not any(k.startswith(("robots.", "cameras.")) for k in names)
    env = {
        "ARENA_GATEWAY_DRIVE_HZ": "12.5",
        "ARENA_SERVER_ALLOWED_HOSTS": '["Arena.Local"]',
        "ARENA_MISSIONS_AREA_M": "[0, 0, 2, 1.5]",
        "ARENA_SERVER_LOG_LEVEL": "DEBUG",
        "ARENA_GAME_LIVES": "5",
        "ARENA_GAME_BOUNDS_M": "ignored: a table has no variable",
    }
    text = "[game]\nbounds_m = { x_min = 0, y_min = 0, x_max = 2, y_max = 1.5 }\n"
    config = load_layered(str(config_file(tmp_path, text)), {}, env)
    assert config.gateway.drive_hz == 12.5
    assert config.server.allowed_hosts == ("arena.local",)
    assert config.missions.area_m == (0.0, 0.0, 2.0, 1.5)
    assert config.server.log_level == "DEBUG"
    assert config.game is not None and config.game.lives == 5


@pytest.mark.parametrize(
    ("environ", "message"),
    [
        ({"ARENA_SERVER_PORT": "70000"}, "ARENA_SERVER_PORT: 70000 is outside 1..65535"),
        ({"ARENA_SERVER_PORT": "eighty"}, "ARENA_SERVER_PORT: 'eighty' is not an integer"),
        ({"ARENA_SERVER_PORT": "8.5"}, "ARENA_SERVER_PORT: must be an integer, not a number"),
        ({"ARENA_SERVER_PORT": "18080"}, "ARENA_SERVER_PORT: 18080 is also gateway.main_port"),
        (
            {"ARENA_GATEWAY_MAIN_PORT": "8090"},
            "arena.toml: server.port: 8090 is also gateway.main_port",
        ),
        ({"ARENA_SERVER_LOG_LEVEL": "LOUD"}, "ARENA_SERVER_LOG_LEVEL: 'LOUD' is not one of"),
        ({"ARENA_GATEWAY_DRIVE_HZ": "-1"}, "ARENA_GATEWAY_DRIVE_HZ: -1 must be positive"),
        ({"ARENA_GAME_LIVES": "5"}, "ARENA_GAME_LIVES: there is no game: no [game] table"),
        ({"ARENA_MISSIONS_AREA_M": "[2, 0, 1, 1]"}, "ARENA_MISSIONS_AREA_M: [2.0, 0.0, 1.0, 1.0]"),
    ],
)
def test_a_bad_variable_is_named_with_the_reason(
    tmp_path: Path, environ: dict[str, str], message: str
) -> None:
    assert error_of(tmp_path, environ).startswith(message)


def test_a_bad_flag_is_named_and_wins_over_a_good_variable(tmp_path: Path) -> None:
    message = error_of(tmp_path, {"ARENA_SERVER_PORT": "8091"}, {"server.port": ("--port", "0")})
    assert message == "--port: 0 is outside 1..65535"


def test_a_secret_from_the_environment_is_never_repeated(tmp_path: Path) -> None:
    message = error_of(tmp_path, {"ARENA_OPERATOR_PASSWORD": "short"})
    assert message.startswith("ARENA_OPERATOR_PASSWORD: must be 8-")
    assert "short" not in message
    config = load_layered(
        str(config_file(tmp_path, "[operator]\npassword = 'from the file'\n")),
        {},
        {
            "ARENA_OPERATOR_PASSWORD": "from the environment",
            "ARENA_DATABASE_URL": "postgresql://u:pw@h/db",
        },
    )
    assert config.operator.password == "from the environment"
    assert config.database.url == "postgresql://u:pw@h/db"
    assert "from the environment" not in repr(config) and "pw@h" not in repr(config)


def test_paths_from_flags_and_variables_count_from_the_working_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    folder = tmp_path / "conf"
    folder.mkdir()
    path = str(config_file(folder, "[server]\ndata_dir = 'from-file'\n"))
    monkeypatch.chdir(tmp_path)
    assert load_layered(path, {}, {}).server.data_dir == folder / "from-file"
    env = {"ARENA_DATA_DIR": "from-env"}
    assert load_layered(path, {}, env).server.data_dir == tmp_path / "from-env"
    flag = {"server.data_dir": ("--data-dir", "from-flag")}
    assert load_layered(path, flag, env).server.data_dir == tmp_path / "from-flag"


def test_the_config_path_is_the_flag_then_arena_config_then_arena_toml_here(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "a").mkdir()
    here = config_file(tmp_path, "[server]\nport = 8101\n")
    other = config_file(tmp_path / "a", "[server]\nport = 8102\n")
    monkeypatch.chdir(tmp_path)
    assert load_layered(None, {}, {}).path == Path("arena.toml") and here.exists()
    assert load_layered(None, {}, {"ARENA_CONFIG": str(other)}).server.port == 8102
    assert load_layered(str(here), {}, {"ARENA_CONFIG": str(other)}).server.port == 8101
    with pytest.raises(ConfigError, match=r"none.toml: file not found \(from ARENA_CONFIG\)$"):
        load_layered(None, {}, {"ARENA_CONFIG": "none.toml"})
    monkeypatch.chdir(tmp_path / "a")
    (tmp_path / "a" / "arena.toml").unlink()
    with pytest.raises(ConfigError, match=r"give --config FILE or set ARENA_CONFIG"):
        load_layered(None, {}, {})


def run_serve(environ: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    """`arena serve ARGS` with `environ` added to a clean ARENA_* environment."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("ARENA_")} | environ
    return subprocess.run(
        [*ARENA, "serve", *args], capture_output=True, text=True, timeout=60, cwd=REPO,
        env=env, check=False,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("environ", "line"),
    [
        ({"ARENA_SERVER_PORT": "70000"}, "arena: ARENA_SERVER_PORT: 70000 is outside 1..65535"),
        ({"ARENA_DATA_DIR": ""}, None),  # empty: unset, so the config file's bad key shows
        (
            {"ARENA_OPERATOR_PASSWORD": "hunter2"},
            "arena: ARENA_OPERATOR_PASSWORD: must be 8-4096 characters long",
        ),
    ],
)
def test_arena_serve_exits_2_with_one_line_on_a_bad_variable(
    tmp_path: Path, environ: dict[str, str], line: str | None
) -> None:
    config = config_file(tmp_path, "[server]\nport = 'x'\n" if line is None else "")
    result = run_serve({**environ, "ARENA_CONFIG": str(config)})
    assert result.returncode == 2, result.stderr
    expected = line or "arena: arena.toml: server.port: must be an integer, not a string"
    assert result.stderr.strip().splitlines() == [expected]
    assert "hunter2" not in result.stderr + result.stdout


def test_arena_serve_without_a_config_says_how_to_give_one(tmp_path: Path) -> None:
    result = run_serve({"ARENA_CONFIG": str(tmp_path / "missing.toml")})
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"arena: {tmp_path}/missing.toml: file not found (from ARENA_CONFIG)"
    ]


@pytest.fixture
def arena_dir() -> Iterator[Path]:
    """A data folder under the system temp dir that the postgres user can traverse."""
    with tempfile.TemporaryDirectory(prefix="arena-env-") as folder:
        os.chmod(folder, 0o755)
        yield Path(folder)


@pytest.mark.slow
def test_arena_serve_takes_its_config_port_data_dir_and_password_from_the_environment(
    arena_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    config = config_file(arena_dir, f"[server]\nport = {free_port()}\ndata_dir = 'unused'\n")
    server = Server(config, arena_dir / "data")
    server.args = ["serve"]  # everything from the environment
    monkeypatch.setenv("ARENA_CONFIG", str(config))
    monkeypatch.setenv("ARENA_SERVER_PORT", str(server.port))
    monkeypatch.setenv("ARENA_DATA_DIR", str(arena_dir / "data"))
    monkeypatch.setenv("ARENA_OPERATOR_PASSWORD", "correct horse battery")
    assert server.start()["database"] == "ok"
    try:
        assert (arena_dir / "data").is_dir() and not (arena_dir / "unused").exists()
        login = urllib.request.Request(
            f"{server.url}/api/operator/login",
            data=json.dumps({"password": "correct horse battery"}).encode(),
            headers={"Content-Type": "application/json"},
        )
        with urllib.request.urlopen(login, timeout=10) as response:
            assert json.loads(response.read()) == {"operator": True}
        assert get_json(f"{server.url}/api/operator/session")["enabled"] is True
    finally:
        code, log = server.stop()
    assert code == 0, log
    assert "correct horse battery" not in log
