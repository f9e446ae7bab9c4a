"""The embedded PostgreSQL trusts nothing local: without its password nobody connects, over
loopback TCP or its Unix socket, as this OS user or another; an older trusting cluster is secured
at its next start with its data kept."""

from __future__ import annotations

import asyncio
import os
import shutil
import stat
from pathlib import Path

import asyncpg
import pytest

from arena.store import binaries
from arena.store.cluster import HBA, PASSWORD_FILE, EmbeddedPostgres
from tests.pg import make_temp_root

# What versions before this one wrote, with initdb --auth-local=trust --auth-host=trust.
OLD_HBA = (
    "# Written by arena: trust, but only over the private socket and loopback.\n"
    "local all all trust\n"
    "host  all all 127.0.0.1/32 trust\n"
)


@pytest.fixture
def private_root():
    """A temp root for a cluster of the test's own."""
    root = make_temp_root("arena-pg-auth-")
    yield root
    shutil.rmtree(root, ignore_errors=True)


async def refused(**connect: object) -> str:
    """The error of a connection attempt that must fail."""
    with pytest.raises((asyncpg.PostgresError, OSError)) as caught:
        conn = await asyncpg.connect(timeout=10, **connect)  # type: ignore[arg-type]
        await conn.close()
    return str(caught.value)


async def psql_as(user: str, *args: str) -> tuple[int, str]:
    """`runuser -u USER -- psql -w ARGS` (never prompts); its exit code and output."""
    proc = await asyncio.create_subprocess_exec(
        "runuser", "-u", user, "--", shutil.which("psql") or "psql", "-w", *args,
        stdin=asyncio.subprocess.DEVNULL, stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.STDOUT, env={"PATH": os.environ.get("PATH", ""), "HOME": "/"},
    )  # fmt: skip
    out, _ = await proc.communicate()
    return proc.returncode or 0, out.decode(errors="replace")


async def test_no_connection_without_the_password(private_root: Path) -> None:
    cluster = EmbeddedPostgres(private_root / "postgres")
    dsn = await cluster.start()
    try:
        data = cluster.data_dir
        assert "trust" not in (data / "pg_hba.conf").read_text()
        secret = data / PASSWORD_FILE
        assert stat.S_IMODE(secret.stat().st_mode) == 0o600
        assert secret.stat().st_uid == binaries.server_account().uid
        port = cluster.port
        assert "password" in await refused(host="127.0.0.1", port=port, user="arena")
        assert "password" in await refused(
            host="127.0.0.1", port=port, user="arena", password="guess"
        )
        assert "password" in await refused(host=str(data), port=port, user="arena")
        conn = await asyncpg.connect(dsn)
        try:
            assert await conn.fetchval("SELECT current_user") == "arena"
        finally:
            await conn.close()
        if os.geteuid() != 0 or shutil.which("psql") is None:
            return  # another OS user needs root to become
        code, out = await psql_as(
            "nobody", "-h", "127.0.0.1", "-p", str(port), "-U", "arena", "-c", "SELECT 1", "arena"
        )
        assert code != 0 and "password" in out, out
        code, out = await psql_as(
            "nobody", "-h", str(data), "-p", str(port), "-U", "arena", "-c", "SELECT 1", "arena"
        )
        assert code != 0, out  # the socket is in a directory only the server's account enters
        assert "Permission denied" in out or "No such file" in out, out
        proc = await asyncio.create_subprocess_exec(
            "runuser", "-u", "nobody", "--", "cat", str(secret),
            stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT,
        )  # fmt: skip
        out_bytes, _ = await proc.communicate()
        assert proc.returncode != 0 and cluster.dsn().split(":")[2].split("@")[0] not in (
            out_bytes.decode(errors="replace")
        )
    finally:
        await cluster.stop()


async def test_an_older_trusting_cluster_is_secured_at_start_with_its_data(
    private_root: Path,
) -> None:
    data = private_root / "postgres"
    cluster = EmbeddedPostgres(data)
    dsn = await cluster.start()
    try:
        conn = await asyncpg.connect(dsn)
        try:
            await conn.execute("CREATE TABLE scores (nick text, score int)")
            await conn.execute("INSERT INTO scores VALUES ('ada', 4200)")
        finally:
            await conn.close()
    finally:
        await cluster.stop()
    # The data directory as an older version left it: trust, no password.
    (data / "pg_hba.conf").write_text(OLD_HBA)
    (data / PASSWORD_FILE).unlink()
    old_port = cluster.port
    again = EmbeddedPostgres(data)
    dsn = await again.start()
    try:
        assert (data / "pg_hba.conf").read_text() == HBA
        assert stat.S_IMODE((data / PASSWORD_FILE).stat().st_mode) == 0o600
        assert again.port == old_port
        assert "password" in await refused(host="127.0.0.1", port=again.port, user="arena")
        conn = await asyncpg.connect(dsn)
        try:
            assert await conn.fetchval("SELECT score FROM scores WHERE nick = 'ada'") == 4200
        finally:
            await conn.close()
    finally:
        await again.stop()
