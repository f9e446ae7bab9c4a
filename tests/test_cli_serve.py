"""The CLI as a subprocess: help, bad configs, and `arena serve` against its embedded PostgreSQL."""

from __future__ import annotations

import asyncio
import os
import signal
import socket
import subprocess
import tempfile
import time
import urllib.request
import uuid
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path

import pytest

from tests.config_kit import write_config
from tests.robots_kit import robot_table
from tests.serve_kit import ARENA, REPO, Server, free_port, get_json


def run_cli(*args: str, timeout: float = 30) -> subprocess.CompletedProcess[str]:
    """Run `arena ARGS` and capture its output."""
    return subprocess.run(
        [*ARENA, *args], capture_output=True, text=True, timeout=timeout, cwd=REPO, check=False
    )


def postgres_processes(data_dir: Path) -> list[str]:
    """Command lines of running postgres processes that use `data_dir`."""
    out = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True, check=True).stdout
    return [line for line in out.splitlines() if "postgres" in line and str(data_dir) in line]


@pytest.fixture
def arena_dir() -> Iterator[Path]:
    """A data folder under the system temp dir that the postgres user can traverse."""
    with tempfile.TemporaryDirectory(prefix="arena-cli-") as folder:
        os.chmod(folder, 0o755)
        yield Path(folder)


def test_help_lists_the_commands() -> None:
    result = run_cli("--help")
    assert result.returncode == 0
    assert "serve" in result.stdout


def test_bad_config_exits_2_with_one_line(tmp_path: Path) -> None:
    config = tmp_path / "arena.toml"
    config.write_text("[server]\nport = 'x'\n")
    result = run_cli("serve", "--config", str(config))
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "arena: arena.toml: server.port: must be an integer, not a string"
    ]
    missing = run_cli("serve", "--config", str(tmp_path / "none.toml"))
    assert missing.returncode == 2 and "file not found" in missing.stderr
    assert "Traceback" not in result.stderr + missing.stderr


def test_bad_mission_file_exits_2_naming_file_row_and_reason(tmp_path: Path) -> None:
    config = tmp_path / "arena.toml"
    write_config(
        config, {"missions": {"area_m": [0, 0, 2, 1.5]}, "robots": [robot_table("r1", 20)]}
    )
    mission = tmp_path / "goals.csv"
    mission.write_text("agent,x,y\n1,0.5,0.5\n1,3.0,0.5\n")
    result = run_cli("serve", "--config", str(config), "--mission", str(mission))
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "arena: --mission: goals.csv: row 3: point (3, 0.5) is outside the arena "
        "[0, 2] x [0, 1.5] m"
    ]


def test_bad_arguments_exit_2() -> None:
    result = run_cli("serve")
    assert result.returncode == 2
    assert "--config" in result.stderr


@pytest.mark.slow
def test_serve_health_sigterm_and_restart_keeps_scores(arena_dir: Path) -> None:
    from arena.store import GameResult, Store

    config = arena_dir / "arena.toml"
    config.write_text('[markers]\ndictionary = "DICT_4X4_50"\n')
    data_dir = arena_dir / "data"

    first = Server(config, data_dir)
    health = first.start()
    assert health["status"] == "ok" and health["database"] == "ok"
    assert postgres_processes(data_dir), "the embedded cluster should be running"
    code, log = first.stop()
    assert code == 0, log
    assert "Traceback" not in log
    # The process ends without the interpreter's teardown, but its last log line is written.
    assert log.rstrip().splitlines()[-1].endswith("arena.cli.serve: stopped"), log[-500:]
    assert postgres_processes(data_dir) == [], "SIGTERM must stop the embedded cluster"

    async def record() -> None:
        store = await Store.open(None, data_dir)
        try:
            now = datetime.now(UTC)
            result = GameResult(id=uuid.uuid4(), started_at=now, ended_at=now, players=2,
                                rounds_reached=7, score=4242, robots=("ide1202", "ide1203"))  # fmt: skip
            await store.record_game(result, nickname="Ada")
        finally:
            await store.close()

    asyncio.run(record())

    second = Server(config, data_dir)
    assert second.start()["database"] == "ok"
    try:
        scores = get_json(f"{second.url}/api/highscores?players=2&limit=5")["scores"]
        assert [(s["nickname"], s["score"]) for s in scores] == [("Ada", 4242)]
        bad = urllib.request.Request(f"{second.url}/api/highscores?players=11")
        with pytest.raises(urllib.error.HTTPError) as info:
            urllib.request.urlopen(bad, timeout=5)
        assert info.value.code == 400
    finally:
        code, log = second.stop()
    assert code == 0, log
    assert postgres_processes(data_dir) == []


def test_port_in_use_exits_1_with_one_line_and_stops_the_cluster(arena_dir: Path) -> None:
    config = arena_dir / "arena.toml"
    config.write_text("")
    data_dir = arena_dir / "data"
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = run_cli("serve", "--config", str(config), "--port", str(port),
                         "--data-dir", str(data_dir), timeout=60)  # fmt: skip
    assert result.returncode == 1, result.stderr
    assert f"cannot start: cannot listen on 127.0.0.1:{port}" in result.stderr
    assert "Traceback" not in result.stderr
    assert postgres_processes(data_dir) == []


def test_port_flag_is_checked_like_the_config(tmp_path: Path) -> None:
    config = tmp_path / "arena.toml"
    config.write_text("")
    clash = run_cli("serve", "--config", str(config), "--port", "18083")
    assert clash.returncode == 2
    assert clash.stderr.strip() == "arena: --port: 18083 is inside gateway.pool_ports 18081-18090"
    silly = run_cli("serve", "--config", str(config), "--port", "70000")
    assert silly.returncode == 2
    assert silly.stderr.strip() == "arena: --port: 70000 is outside 1..65535"


def test_a_second_server_on_the_same_data_dir_exits_and_the_first_notices_a_lost_database(
    arena_dir: Path,
) -> None:
    config = arena_dir / "arena.toml"
    config.write_text("")
    data_dir = arena_dir / "data"
    first = Server(config, data_dir)
    assert first.start()["database"] == "ok"
    try:
        before = sorted(p.name for p in data_dir.iterdir())
        pid_file = (data_dir / "postgres" / "postmaster.pid").read_text()
        second = run_cli("serve", "--config", str(config), "--port", str(free_port()),
                         "--data-dir", str(data_dir), timeout=30)  # fmt: skip
        assert second.returncode == 1, second.stderr
        assert f"in use by process {first.process.pid}" in second.stderr, second.stderr
        assert "Traceback" not in second.stderr
        # It touched nothing: the first server's database still runs and answers.
        assert sorted(p.name for p in data_dir.iterdir()) == before
        assert (data_dir / "postgres" / "postmaster.pid").read_text() == pid_file
        assert get_json(f"{first.url}/health")["database"] == "ok"
        assert get_json(f"{first.url}/api/highscores?players=1")["scores"] == []

        # Someone stops the first server's PostgreSQL behind its back: it notices and says so.
        postmaster = int(pid_file.splitlines()[0])
        os.kill(postmaster, signal.SIGINT)  # what `pg_ctl stop -m fast` sends
        deadline = time.monotonic() + 15
        while get_json(f"{first.url}/health")["database"] != "down":
            assert time.monotonic() < deadline, "the lost database was never noticed"
            time.sleep(0.2)
        # One clear finding whenever the watchdog looks (shutting down or gone alike).
        first.wait_for_log("database went away: the embedded PostgreSQL in")
    finally:
        code, log = first.stop()
    cluster = (data_dir / "postgres").resolve()
    assert f"database went away: the embedded PostgreSQL in {cluster} is no longer running" in log
    assert log.count("database went away") == 1, log
    assert "runs but does not answer" not in log, log
    assert code == 0, log
