"""PostgreSQL test fixtures: one throwaway embedded cluster per session, one database per test."""

from __future__ import annotations

import asyncio
import os
import shutil
import tempfile
import uuid
from collections.abc import AsyncIterator, Iterator
from pathlib import Path

import asyncpg
import pytest

from arena.store.cluster import EmbeddedPostgres
from arena.store.errors import ClusterError


def make_temp_root(prefix: str) -> Path:
    """A fresh directory under the system temp dir that the `postgres` user can traverse."""
    root = Path(tempfile.mkdtemp(prefix=prefix))
    root.chmod(0o711)  # mkdtemp makes it 0700; the server may run as another user
    return root


@pytest.fixture(scope="session")
def pg_cluster() -> Iterator[EmbeddedPostgres]:
    """A running EmbeddedPostgres, started like the embedded default; stopped after the session.

    Skips (fails under CI=true) when no PostgreSQL server binaries are installed.
    """
    root = make_temp_root("arena-pg-")
    cluster = EmbeddedPostgres(root / "postgres")
    try:
        asyncio.run(cluster.start())
    except ClusterError as err:
        shutil.rmtree(root, ignore_errors=True)
        if os.environ.get("CI") == "true":
            pytest.fail(f"cannot start PostgreSQL: {err}")
        pytest.skip(f"cannot start PostgreSQL: {err}")
    try:
        yield cluster
    finally:
        asyncio.run(cluster.stop())
        shutil.rmtree(root, ignore_errors=True)


@pytest.fixture
async def pg_database(pg_cluster: EmbeddedPostgres) -> AsyncIterator[str]:
    """The DSN of a new, empty database on the session cluster, dropped after the test."""
    name = f"test_{uuid.uuid4().hex[:12]}"
    conn = await asyncpg.connect(pg_cluster.dsn("postgres"))
    try:
        await conn.execute(f'CREATE DATABASE "{name}"')
    finally:
        await conn.close()
    yield pg_cluster.dsn(name)
    if not pg_cluster.running:  # a test that stopped the cluster and failed before restarting
        await pg_cluster.start()
    conn = await asyncpg.connect(pg_cluster.dsn("postgres"))
    try:
        await conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
    finally:
        await conn.close()
