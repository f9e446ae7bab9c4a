"""The embedded cluster: reuse across restarts, crashes, stale pid files, permission checks."""

from __future__ import annotations

import asyncio
import contextlib
import os
import shutil
import signal
from pathlib import Path

import asyncpg
import pytest

from arena.store import binaries, procs
from arena.store.cluster import EmbeddedPostgres
from arena.store.errors import ClusterError
from tests.pg import make_temp_root


def server_processes(data_dir: Path) -> set[int]:
    """The running postmaster of `data_dir` and all its children."""
    pid = EmbeddedPostgres(data_dir).postmaster_pid
    if pid is None or not procs.is_alive(pid):
        return set()
    return {pid} | {p for p in procs.descendants(pid) if procs.is_alive(p)}


async def query(dsn: str, sql: str, *args: object) -> object:
    """One value from a fresh connection."""
    conn = await asyncpg.connect(dsn)
    try:
        return await conn.fetchval(sql, *args)
    finally:
        await conn.close()


async def execute(dsn: str, sql: str) -> None:
    """Run a script of statements on a fresh connection."""
    conn = await asyncpg.connect(dsn)
    try:
        await conn.execute(sql)
    finally:
        await conn.close()


@pytest.fixture
def private_root():
    """A temp root for a cluster of the test's own."""
    root = make_temp_root("arena-pg-own-")
    yield root
    shutil.rmtree(root, ignore_errors=True)


async def test_cluster_is_reused_across_restarts_and_leaves_no_process(private_root: Path) -> None:
    cluster = EmbeddedPostgres(private_root / "postgres")
    dsn = await cluster.start()
    try:
        assert dsn.startswith("postgresql://arena:")
        await execute(dsn, "CREATE TABLE kept (v text); INSERT INTO kept VALUES ('survives')")
        family = server_processes(cluster.data_dir)
        assert len(family) > 1  # postmaster plus its helpers
        if os.geteuid() == 0:
            assert (private_root / "postgres").stat().st_uid != 0  # run as `postgres`
    finally:
        await cluster.stop()
    assert not any(procs.is_alive(pid) for pid in family)
    assert not (cluster.data_dir / "postmaster.pid").exists()

    again = EmbeddedPostgres(private_root / "postgres")
    assert await again.start() == dsn  # same recorded port
    try:
        assert await query(dsn, "SELECT v FROM kept") == "survives"
        adopter = EmbeddedPostgres(private_root / "postgres")
        assert await adopter.start() == dsn  # a live server of this directory is adopted
    finally:
        await again.stop()
    assert server_processes(cluster.data_dir) == set()


@pytest.mark.parametrize("victims", ["postmaster", "all"])
async def test_restart_after_the_server_was_killed(
    pg_cluster: EmbeddedPostgres, victims: str
) -> None:
    dsn = pg_cluster.dsn("postgres")
    await execute(
        dsn, "CREATE TABLE IF NOT EXISTS crash_probe (v int); INSERT INTO crash_probe VALUES (7)"
    )
    idle = await asyncpg.connect(dsn)  # a backend that outlives a killed postmaster for a moment
    postmaster = pg_cluster.postmaster_pid
    assert postmaster is not None
    family = server_processes(pg_cluster.data_dir)
    for pid in family if victims == "all" else {postmaster}:
        with contextlib.suppress(ProcessLookupError):  # a helper may exit on its own meanwhile
            os.kill(pid, signal.SIGKILL)
    assert await procs.wait_gone({postmaster}, within=5.0)
    assert (pg_cluster.data_dir / "postmaster.pid").exists()  # left behind by the crash
    await pg_cluster.start()
    assert pg_cluster.postmaster_pid != postmaster
    assert await query(dsn, "SELECT max(v) FROM crash_probe") == 7
    assert not any(procs.is_alive(pid) for pid in family)
    idle.terminate()


async def test_stale_pid_file_naming_a_live_unrelated_process(pg_cluster: EmbeddedPostgres) -> None:
    await pg_cluster.stop()
    pidfile = pg_cluster.data_dir / "postmaster.pid"
    impostor = await asyncio.create_subprocess_exec("sleep", "30")
    try:
        # After a reboot the old PID often belongs to something else; postgres alone would refuse.
        pidfile.write_text(f"{impostor.pid}\n{pg_cluster.data_dir}\n0\n{pg_cluster.port}\n")
        await pg_cluster.start()
        assert pg_cluster.running
        assert pg_cluster.postmaster_pid != impostor.pid
        assert await query(pg_cluster.dsn("postgres"), "SELECT 1") == 1
    finally:
        impostor.kill()
        await impostor.wait()


async def test_port_taken_by_someone_else_moves_the_cluster(pg_cluster: EmbeddedPostgres) -> None:
    await pg_cluster.stop()
    old_port = pg_cluster.port
    squatter = await asyncio.start_server(lambda r, w: w.close(), "127.0.0.1", old_port)
    try:
        await pg_cluster.start()
        assert pg_cluster.port != old_port
        assert await query(pg_cluster.dsn("postgres"), "SELECT 1") == 1
    finally:
        squatter.close()
        await squatter.wait_closed()


@pytest.mark.skipif(os.geteuid() != 0, reason="the postgres-user check applies when run as root")
async def test_untraversable_parent_is_reported_before_initdb(private_root: Path) -> None:
    home = private_root / "home"
    home.mkdir(mode=0o700)
    home.chmod(0o700)
    cluster = EmbeddedPostgres(home / "checkout" / ".arena" / "postgres")
    with pytest.raises(ClusterError, match=rf"cannot enter {home} .*chmod o\+x {home}"):
        await cluster.start()
    assert not cluster.data_dir.exists()


async def test_non_empty_directory_without_a_cluster_is_refused(private_root: Path) -> None:
    data_dir = private_root / "postgres"
    data_dir.mkdir()
    (data_dir / "notes.txt").write_text("not a database")
    with pytest.raises(ClusterError, match="holds no PostgreSQL cluster"):
        await EmbeddedPostgres(data_dir).start()


async def test_binaries_of_another_major_version_are_refused_with_the_fix(
    pg_cluster: EmbeddedPostgres,
) -> None:
    installed = await binaries.server_major_version(await binaries.find_bindir())
    with pytest.raises(ClusterError, match=rf"created by PostgreSQL 9 but only {installed} "):
        await binaries.find_bindir("9")
    assert await binaries.find_bindir(installed) == await binaries.find_bindir()


async def test_data_directory_too_long_for_a_socket_is_refused(private_root: Path) -> None:
    deep = private_root.joinpath(*["d" * 30] * 4, "postgres")
    with pytest.raises(ClusterError, match="too long for a Unix socket"):
        await EmbeddedPostgres(deep).start()


def test_dsn_before_start_is_an_error(private_root: Path) -> None:
    with pytest.raises(ClusterError, match="not started"):
        EmbeddedPostgres(private_root / "postgres").dsn()
