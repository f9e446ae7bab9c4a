"""Finding the PostgreSQL server binaries and the system user that may run them."""

from __future__ import annotations

import asyncio
import os
import pwd
import re
import shutil
import stat
from dataclasses import dataclass
from pathlib import Path

from arena.store.errors import ClusterError

REQUIRED_PROGRAMS = ("initdb", "pg_ctl", "postgres")
SYSTEM_USER = "postgres"
INSTALL_HINT = (
    "PostgreSQL server binaries (initdb, pg_ctl, postgres) not found via pg_config --bindir, "
    "/usr/lib/postgresql/*/bin or PATH; install Debian's `postgresql` package "
    "(apt-get install postgresql), or point arena at an existing PostgreSQL server"
)


@dataclass(frozen=True, slots=True)
class RunAs:
    """The account the server binaries run as: the current user, or `postgres` when root."""

    name: str
    uid: int
    gid: int
    groups: frozenset[int]
    prefix: tuple[str, ...] = ()
    """Command prefix that switches to this account (empty when it is us already)."""


def has_programs(bindir: Path) -> bool:
    """True when `bindir` holds executable initdb, pg_ctl and postgres."""
    return all(os.access(bindir / name, os.X_OK) for name in REQUIRED_PROGRAMS)


def _version_key(path: Path) -> tuple[int, ...]:
    """Sort key of /usr/lib/postgresql/<version>/bin: the version as numbers."""
    return tuple(int(part) for part in re.findall(r"\d+", path.parent.name)) or (0,)


DEBIAN_ROOT = Path("/usr/lib/postgresql")


def packaged_bindirs(root: Path = DEBIAN_ROOT) -> list[Path]:
    """Debian's versioned bin directories, newest first."""
    return sorted(root.glob("*/bin"), key=_version_key, reverse=True)


async def _pg_config_bindir(search_path: str | None) -> Path | None:
    """`pg_config --bindir`, or None when pg_config is missing or fails."""
    pg_config = shutil.which("pg_config", path=search_path)
    if pg_config is None:
        return None
    proc = await asyncio.create_subprocess_exec(
        pg_config,
        "--bindir",
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.DEVNULL,
    )
    out, _ = await proc.communicate()
    text = out.decode(errors="replace").strip()
    return Path(text) if proc.returncode == 0 and text else None


def _usable(pg_config: Path | None, packaged_root: Path, search_path: str | None) -> list[Path]:
    """Directories with the server programs in preference order (pg_config, Debian, PATH)."""
    candidates = [pg_config] if pg_config else []
    candidates += packaged_bindirs(packaged_root)
    initdb = shutil.which("initdb", path=search_path)
    if initdb:
        candidates.append(Path(initdb).resolve().parent)
    found: list[Path] = []
    for path in candidates:
        if path.is_dir() and has_programs(path) and path.resolve() not in found:
            found.append(path.resolve())
    return found


async def candidate_bindirs(
    packaged_root: Path = DEBIAN_ROOT, search_path: str | None = None
) -> list[Path]:
    """Every directory with the server programs, in preference order, without duplicates.

    `search_path` replaces $PATH for finding pg_config and initdb (None: use $PATH).
    """
    return _usable(await _pg_config_bindir(search_path), packaged_root, search_path)


async def server_major_version(bindir: Path) -> str:
    """The major version of `bindir/postgres` ("15" for "postgres (PostgreSQL) 15.8")."""
    proc = await asyncio.create_subprocess_exec(
        str(bindir / "postgres"),
        "--version",
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.STDOUT,
    )
    out, _ = await proc.communicate()
    match = re.search(r"\) (\d+)", out.decode(errors="replace"))
    if proc.returncode != 0 or match is None:
        raise ClusterError(f"{bindir / 'postgres'} --version failed: {out.decode().strip()}")
    return match.group(1)


async def find_bindir(
    cluster_version: str | None = None,
    *,
    packaged_root: Path = DEBIAN_ROOT,
    search_path: str | None = None,
) -> Path:
    """The newest server bin directory, or the one matching an existing cluster's version."""
    candidates = await candidate_bindirs(packaged_root, search_path)
    if not candidates:
        raise ClusterError(INSTALL_HINT)
    if cluster_version is None:
        return candidates[0]
    versions = {}
    for bindir in candidates:
        versions[bindir] = await server_major_version(bindir)
        if versions[bindir] == cluster_version:
            return bindir
    have = ", ".join(f"{v} ({p})" for p, v in versions.items())
    raise ClusterError(
        f"the cluster was created by PostgreSQL {cluster_version} but only {have} is installed; "
        f"install postgresql-{cluster_version} or upgrade the data directory with pg_upgrade"
    )


def server_account() -> RunAs:
    """Who runs the server: ourselves, or the `postgres` system user when we are root."""
    if os.geteuid() != 0:
        entry = pwd.getpwuid(os.geteuid())
        return RunAs(entry.pw_name, entry.pw_uid, entry.pw_gid, frozenset(os.getgroups()))
    try:
        entry = pwd.getpwnam(SYSTEM_USER)
    except KeyError:
        raise ClusterError(
            f"running as root, so PostgreSQL must run as the `{SYSTEM_USER}` system user, which "
            "does not exist; install Debian's `postgresql` package (it creates that user)"
        ) from None
    runuser = shutil.which("runuser") or shutil.which("runuser", path="/usr/sbin:/sbin")
    if runuser is None:
        raise ClusterError(
            "running as root, so PostgreSQL must run as the `postgres` user via runuser, "
            "which is missing; install Debian's `util-linux` package"
        )
    groups = frozenset(os.getgrouplist(entry.pw_name, entry.pw_gid))
    prefix = (runuser, "-u", entry.pw_name, "--")
    return RunAs(entry.pw_name, entry.pw_uid, entry.pw_gid, groups, prefix)


def can_traverse(path: Path, account: RunAs) -> bool:
    """True when `account` has search (x) permission on directory `path`, by its mode bits."""
    info = path.stat()
    if account.uid == 0:
        return True
    if info.st_uid == account.uid:
        return bool(info.st_mode & stat.S_IXUSR)
    if info.st_gid in account.groups:
        return bool(info.st_mode & stat.S_IXGRP)
    return bool(info.st_mode & stat.S_IXOTH)


def check_parents_traversable(data_dir: Path, account: RunAs) -> None:
    """Raise ClusterError naming the first parent of `data_dir` that `account` cannot enter."""
    for parent in reversed(data_dir.absolute().parents):
        if not can_traverse(parent, account):
            raise ClusterError(
                f"the PostgreSQL data directory {data_dir} is unreachable for the "
                f"`{account.name}` user that runs the server: it cannot enter {parent} "
                f"(mode {stat.filemode(parent.stat().st_mode)}). Fix it with "
                f"`chmod o+x {parent}`, or use a data directory outside it (--data-dir)"
            )
