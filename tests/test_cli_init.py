"""`arena init`: the written arena.toml serves as it is; overwriting needs --force; the systemd unit."""

from __future__ import annotations

import asyncio
import os
import shlex
import shutil
import stat
import subprocess
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from arena.cli.init import SiteOptions, render_unit, write_site
from arena.config import ConfigError, load_config
from tests.polling import eventually
from tests.serve_kit import ARENA, REPO, Server, free_port, get_json


def run_init(*args: str) -> subprocess.CompletedProcess[str]:
    """`arena init ARGS` as a command."""
    return subprocess.run(
        [*ARENA, "init", *args], capture_output=True, text=True, timeout=60, cwd=REPO, check=False
    )


def unit_settings(text: str) -> dict[str, str]:
    """The `Key=value` lines of a unit file (each key once in ours)."""
    settings = {}
    for line in text.splitlines():
        if "=" in line and not line.startswith(("#", ";", "[")):
            key, _, value = line.partition("=")
            assert key not in settings, f"{key} set twice"
            settings[key] = value
    return settings


@pytest.fixture
def site() -> Iterator[Path]:
    """A folder under the system temp dir that the postgres user can traverse."""
    with tempfile.TemporaryDirectory(prefix="arena-init-") as folder:
        os.chmod(folder, 0o755)
        yield Path(folder) / "site"


def test_the_config_has_a_camera_two_robots_and_a_game(tmp_path: Path) -> None:
    (config,), password = write_site(SiteOptions(tmp_path, camera_url="http://10.1.2.3:8080/video"))
    loaded = load_config(config)
    assert [(c.name, c.source) for c in loaded.cameras] == [("top", "http://10.1.2.3:8080/video")]
    assert [(r.name, r.marker_id) for r in loaded.robots] == [("robot1", 11), ("robot2", 12)]
    tokens = {r.token for r in loaded.robots}
    assert len(tokens) == 2 and all(token and len(token) >= 16 for token in tokens)
    assert loaded.game is not None and loaded.game.bounds_m == (-1.0, -0.75, 1.0, 0.75)
    assert loaded.operator.password == password and len(password) >= 8
    assert loaded.server.data_dir == tmp_path / "data"
    # It holds the password and the tokens: its owner's alone.
    assert stat.S_IMODE(config.stat().st_mode) == 0o600
    # Commented for the person who edits it.
    assert sum(line.startswith("#") for line in config.read_text().splitlines()) >= 20


def test_two_sites_get_their_own_secrets(tmp_path: Path) -> None:
    first = load_config(write_site(SiteOptions(tmp_path / "a"))[0][0])
    second = load_config(write_site(SiteOptions(tmp_path / "b"))[0][0])
    assert first.operator.password != second.operator.password
    assert {r.token for r in first.robots}.isdisjoint(r.token for r in second.robots)


def test_existing_files_are_kept_without_force(tmp_path: Path) -> None:
    config = tmp_path / "arena.toml"
    config.write_text("# mine\n")
    refused = run_init(str(tmp_path), "--systemd")
    assert refused.returncode == 2
    assert refused.stderr.strip() == f"arena: {config}: exists (arena init --force overwrites it)"
    assert config.read_text() == "# mine\n"
    assert not (tmp_path / "arena.service").exists(), "a refusal writes nothing"

    forced = run_init(str(tmp_path), "--systemd", "--force")
    assert forced.returncode == 0, forced.stderr
    assert load_config(config).game is not None
    assert (tmp_path / "arena.service").is_file()
    assert f"wrote {config}" in forced.stdout


@pytest.mark.parametrize(
    ("options", "error"),
    [
        (SiteOptions(Path("x"), camera_url="192.168.1.5:8080"), "--camera: '192.168.1.5:8080'"),
        (SiteOptions(Path("x"), port=0), "--port: 0 is outside 1..65535"),
        (SiteOptions(Path("x"), camera_url='http://a/"\n[x]'), "control characters"),
    ],
)
def test_bad_options_are_refused(tmp_path: Path, options: SiteOptions, error: str) -> None:
    with pytest.raises(ConfigError, match=error.replace("[", r"\[").replace(".", r"\.")):
        write_site(SiteOptions(tmp_path / options.folder, options.camera_url, options.port))
    assert not (tmp_path / "x").exists()


def test_the_unit_restarts_on_failure_and_stops_with_sigterm(tmp_path: Path) -> None:
    settings = unit_settings(render_unit(tmp_path / "arena.toml", user="arena"))
    assert settings["Restart"] == "on-failure"
    assert settings["KillSignal"] == "SIGTERM"
    # SIGTERM to the server alone, which stops its own PostgreSQL; not to the whole group.
    assert settings["KillMode"] == "mixed"
    assert settings["RestartPreventExitStatus"] == "2"
    assert settings["User"] == "arena"
    assert settings["WorkingDirectory"] == str(tmp_path)
    assert shlex.split(settings["ExecStart"])[-4:] == [
        "arena", "serve", "--config", str(tmp_path / "arena.toml"),
    ]  # fmt: skip
    assert "User" not in unit_settings(render_unit(tmp_path / "arena.toml", user=None))


def test_a_path_with_percent_is_escaped_for_systemd(tmp_path: Path) -> None:
    folder = tmp_path / "100%"
    line = unit_settings(render_unit(folder / "arena.toml", user=None)).get("ExecStart", "")
    assert f"{tmp_path}/100%%/arena.toml" in line
    with pytest.raises(ConfigError, match="spaces or quotes"):
        render_unit(tmp_path / "my site" / "arena.toml", user=None)


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze not installed")
def test_systemd_accepts_the_unit(tmp_path: Path) -> None:
    written, _ = write_site(SiteOptions(tmp_path, systemd=True))
    unit = written[1]
    checked = subprocess.run(
        ["systemd-analyze", "verify", str(unit)],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    complaints = [line for line in checked.stderr.splitlines() if unit.name in line]
    assert checked.returncode == 0 and complaints == [], checked.stderr


@pytest.mark.slow
def test_serve_starts_on_the_written_config_and_stops_cleanly_on_sigterm(site: Path) -> None:
    # A camera that is not there yet: a loopback port nothing listens on.
    camera = f"http://127.0.0.2:{free_port()}/video"
    port = free_port()
    made = run_init(str(site), "--camera", camera, "--port", str(port), "--systemd")
    assert made.returncode == 0, made.stderr
    config = site / "arena.toml"
    # Exactly what the unit runs: its ExecStart, no flags added, the config as written.
    exec_start = unit_settings((site / "arena.service").read_text())["ExecStart"]
    server = Server(config, site / "data", command=shlex.split(exec_start))
    server.args, server.port, server.url = [], port, f"http://127.0.0.1:{port}"
    health = server.start()
    try:
        assert health["status"] == "ok" and health["database"] == "ok"
        game = get_json(f"{server.url}/api/game")
        assert game["state"] == "lobby" and game["players"] == []

        def top_camera() -> dict:
            (camera,) = get_json(f"{server.url}/api/cameras")["cameras"]
            return camera["stats"] or {}

        # Not calibrated yet is a status the console shows, not an error.
        stats = asyncio.run(eventually(top_camera, timeout_s=30, until=lambda s: s.get("status")))
        assert (stats["status"], stats["frames"]) == ("not calibrated", 0), stats
        assert "arena calibrate" in stats["detail"]
        robots = get_json(f"{server.url}/api/robots")
        assert {r["name"] for r in robots["robots"]} == {"robot1", "robot2"}
    finally:
        code, log = server.stop()
    assert code == 0, log
    assert "Traceback" not in log
    assert log.rstrip().splitlines()[-1].endswith("arena.cli.serve: stopped"), log[-800:]
    assert (site / "data").is_dir()
