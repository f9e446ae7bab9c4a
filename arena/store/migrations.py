"""Schema migrations: apply pending `sql/NNN_name.sql` files in order, one transaction each."""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TypeAlias

import asyncpg

from arena.store.errors import MigrationError

_LOGGER = logging.getLogger(__name__)

# What the store's queries run on: a connection of their own or one the pool lends them.
Connection: TypeAlias = "asyncpg.Connection | asyncpg.pool.PoolConnectionProxy"

# The checkout's top-level sql/; a built wheel carries it as arena/sql/ (setup.py).
_PACKAGED = Path(__file__).resolve().parents[1] / "sql"
SQL_DIR = _PACKAGED if _PACKAGED.is_dir() else _PACKAGED.parents[1] / "sql"
_FILE_NAME = re.compile(r"^(\d{3})_([a-z0-9_]+)\.sql$")
# Any fixed 64-bit key: serializes concurrent start-ups migrating the same database.
_LOCK_KEY = 0x4172656E61  # "Arena"

_CREATE_TABLE = """
CREATE TABLE IF NOT EXISTS schema_migrations (
    version integer PRIMARY KEY,
    name text NOT NULL,
    applied_at timestamptz NOT NULL DEFAULT now()
)
"""


@dataclass(frozen=True, slots=True)
class Migration:
    """One migration file: its number, its name and its SQL."""

    version: int
    name: str
    sql: str


def load_migrations(directory: Path = SQL_DIR) -> list[Migration]:
    """Every `NNN_name.sql` in `directory`, in version order; rejects gaps, duplicates, strays."""
    if not directory.is_dir():
        raise MigrationError(f"migration directory {directory} does not exist")
    migrations: list[Migration] = []
    for path in sorted(directory.iterdir()):
        if path.suffix != ".sql":
            continue
        match = _FILE_NAME.match(path.name)
        if match is None:
            raise MigrationError(f"{path}: migration files are named NNN_lower_case_name.sql")
        migrations.append(Migration(int(match[1]), match[2], path.read_text(encoding="utf-8")))
    versions = [m.version for m in migrations]
    if versions != list(range(1, len(versions) + 1)):
        raise MigrationError(
            f"{directory}: migrations must be numbered 001, 002, ... without gaps or "
            f"duplicates (found {', '.join(f'{v:03d}' for v in versions) or 'none'})"
        )
    return migrations


def check_known(applied: dict[int, str], known: list[Migration]) -> None:
    """Raise MigrationError when the database holds a migration the code does not know."""
    names = {m.version: m.name for m in known}
    for version, name in sorted(applied.items()):
        if names.get(version) != name:
            raise MigrationError(
                f"the database has migration {version:03d}_{name}, which this code does not "
                f"know (it knows up to {max(names, default=0):03d}); it was written by a newer "
                "or different version of arena: run that version, or use another database"
            )


async def apply_migrations(conn: Connection, directory: Path = SQL_DIR) -> list[Migration]:
    """Bring the database up to date; return the migrations applied now (none when current)."""
    known = load_migrations(directory)
    await conn.execute("SELECT pg_advisory_lock($1)", _LOCK_KEY)
    try:
        await conn.execute(_CREATE_TABLE)
        rows = await conn.fetch("SELECT version, name FROM schema_migrations")
        applied = {row["version"]: row["name"] for row in rows}
        check_known(applied, known)
        done: list[Migration] = []
        for migration in known:
            if migration.version in applied:
                continue
            try:
                async with conn.transaction():
                    await conn.execute(migration.sql)
                    await conn.execute(
                        "INSERT INTO schema_migrations (version, name) VALUES ($1, $2)",
                        migration.version,
                        migration.name,
                    )
            except asyncpg.PostgresError as err:
                raise MigrationError(
                    f"migration {migration.version:03d}_{migration.name}.sql failed and was "
                    f"rolled back: {type(err).__name__}: {err}"
                ) from err
            _LOGGER.info("applied migration %03d_%s", migration.version, migration.name)
            done.append(migration)
        return done
    finally:
        await conn.execute("SELECT pg_advisory_unlock($1)", _LOCK_KEY)
