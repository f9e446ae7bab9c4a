"""A private PostgreSQL cluster in a data directory: initdb once, then pg_ctl start/stop.

Nothing local is trusted: every connection, over loopback TCP or the Unix socket (in the data
directory, which only the server's account can enter), needs the superuser's password
(scram-sha-256). The password is made at the first start, kept in the data directory readable by
its owner only (PASSWORD_FILE), and set in single-user mode before the server ever listens. A data
directory an older version made with `trust` is secured the same way at its next start, its data
kept.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import re
import secrets
import signal
import time
from pathlib import Path
from urllib.parse import quote

import asyncpg

from arena.store import binaries, procs
from arena.store.errors import ClusterError

_LOGGER = logging.getLogger(__name__)

SUPERUSER = "arena"
DATABASE = "arena"
SETTINGS_FILE = "arena.conf"
LOG_FILE = "server.log"
LOG_ROTATE_BYTES = 10 * 1024 * 1024
# A Unix socket path must fit in sun_path (108 bytes with its NUL) on Linux.
SOCKET_PATH_MAX = 107
# initdb, pg_ctl start -w -t 60 and pg_ctl stop -t 30 all finish well within this.
PROGRAM_TIMEOUT = 120.0
PASSWORD_FILE = "arena-password"
HBA = (
    "# Written by arena: every connection needs the password (scram-sha-256), local ones too.\n"
    "local all all scram-sha-256\n"
    "host  all all 127.0.0.1/32 scram-sha-256\n"
)


def _conf_quote(value: str) -> str:
    """A postgresql.conf string literal."""
    return "'" + value.replace("'", "''") + "'"


def _server_env() -> dict[str, str]:
    """Our environment without PG* variables, which would redirect initdb/pg_ctl elsewhere."""
    return {k: v for k, v in os.environ.items() if not k.startswith("PG")}


class EmbeddedPostgres:
    """A PostgreSQL cluster owned by this process, living in `data_dir`."""

    def __init__(self, data_dir: Path, *, database: str = DATABASE) -> None:
        """Prepare (nothing runs yet) a cluster in `data_dir` serving `database`."""
        self.data_dir = Path(
            data_dir
        ).resolve()  # /proc shows the resolved path; compare like with like
        self.database = database
        self.port: int | None = None
        self._bindir: Path | None = None
        self._account: binaries.RunAs | None = None
        self._password: str | None = None
        self._started = False

    def dsn(self, database: str | None = None) -> str:
        """The loopback TCP DSN of `database` (default: the cluster's own database), with the
        password: never log it."""
        if self.port is None or self._password is None:
            raise ClusterError(f"the cluster in {self.data_dir} is not started")
        secret = quote(self._password, safe="")
        name = database or self.database
        return f"postgresql://{SUPERUSER}:{secret}@127.0.0.1:{self.port}/{name}"

    @property
    def postmaster_pid(self) -> int | None:
        """The PID in postmaster.pid, if that file exists and is readable."""
        record = procs.read_pidfile(self.data_dir)
        return record[0] if record else None

    @property
    def running(self) -> bool:
        """True when a postgres server is running on this data directory."""
        pid = self.postmaster_pid
        return pid is not None and procs.serves(pid, self.data_dir)

    @property
    def stopping(self) -> bool:
        """True when the postmaster was told to shut down (it refuses connections, then exits)."""
        return procs.pidfile_status(self.data_dir) == "stopping"

    async def start(self) -> str:
        """Create the cluster if needed, start it (or adopt a running one) and return its DSN."""
        version_file = self.data_dir / "PG_VERSION"
        cluster_version = version_file.read_text().strip() if version_file.exists() else None
        self._bindir = await binaries.find_bindir(cluster_version)
        self._account = binaries.server_account()
        self.data_dir.parent.mkdir(parents=True, exist_ok=True)
        binaries.check_parents_traversable(self.data_dir, self._account)
        socket = self.data_dir / ".s.PGSQL.65535"
        if len(str(socket)) > SOCKET_PATH_MAX:
            raise ClusterError(
                f"the data directory path {self.data_dir} is too long for a Unix socket "
                f"(at most {SOCKET_PATH_MAX - 16} characters); choose a shorter --data-dir"
            )
        if cluster_version is None:
            await self._initdb()
        adopted = await self._adopt_or_clear()
        if self._needs_securing():
            if adopted:  # an older version's server, still running with `trust`
                _LOGGER.warning("restarting the adopted PostgreSQL to secure it")
                await self._run("pg_ctl", "-D", str(self.data_dir), "-m", "fast", "-w", "stop")
                adopted = False
            await self._secure()
        self._password = self._read_password()
        if not adopted:
            await self._start_server()
        self._started = True
        try:
            await self._ensure_database()
        except BaseException:
            await self.stop()
            raise
        _LOGGER.info("embedded PostgreSQL ready on 127.0.0.1:%s (%s)", self.port, self.data_dir)
        return self.dsn()

    async def stop(self) -> None:
        """`pg_ctl stop -m fast`, wait, and make sure no server process of ours is left."""
        if not self._started:
            return
        self._started = False
        record = procs.read_pidfile(self.data_dir)
        if record is None or not procs.serves(record[0], self.data_dir):
            _LOGGER.warning("embedded PostgreSQL in %s was already gone at stop", self.data_dir)
            return
        pid = record[0]
        family = procs.descendants(pid) | {pid}
        try:
            await self._run(
                "pg_ctl", "-D", str(self.data_dir), "-m", "fast", "-w", "-t", "30", "stop"
            )
        except ClusterError as err:
            _LOGGER.warning("fast shutdown failed (%s); killing the server", err)
        if not await procs.wait_gone(family, within=10.0):
            for leftover in family:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(leftover, signal.SIGKILL)
            await procs.wait_gone(family, within=5.0)
        _LOGGER.info("embedded PostgreSQL stopped (%s)", self.data_dir)

    async def _run(self, program: str, *args: str, stdin: bytes | None = None) -> str:
        """Run a server program as the server account without blocking the loop, `stdin` its
        input; its output."""
        assert self._bindir is not None and self._account is not None
        argv = [*self._account.prefix, str(self._bindir / program), *args]
        proc = await asyncio.create_subprocess_exec(
            *argv,
            stdin=asyncio.subprocess.DEVNULL if stdin is None else asyncio.subprocess.PIPE,
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.STDOUT,
            cwd=self.data_dir,
            env=_server_env(),
        )
        try:
            out, _ = await asyncio.wait_for(proc.communicate(stdin), PROGRAM_TIMEOUT)
        except BaseException:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
            await proc.wait()
            raise
        text = out.decode(errors="replace").strip()
        if proc.returncode != 0:
            raise ClusterError(
                f"{program} {' '.join(args)} failed (exit {proc.returncode}): {text}"
            )
        return text

    def _give_to_server(self, path: Path) -> None:
        """Make the server account own `path` (a no-op unless we run the server as another user)."""
        assert self._account is not None
        if self._account.uid != os.geteuid():
            os.chown(path, self._account.uid, self._account.gid)

    def _write_config(self, name: str, text: str) -> None:
        """Write a config file in the data directory, owned by the server account."""
        path = self.data_dir / name
        path.write_text(text, encoding="utf-8")
        self._give_to_server(path)

    async def _initdb(self) -> None:
        """Create the cluster: UTF8, C locale, trust only on the socket and loopback."""
        self.data_dir.mkdir(mode=0o700, exist_ok=True)
        if any(self.data_dir.iterdir()):
            raise ClusterError(
                f"{self.data_dir} is not empty but holds no PostgreSQL cluster (no PG_VERSION); "
                "remove it or choose another --data-dir"
            )
        self._give_to_server(self.data_dir)
        self.data_dir.chmod(0o700)
        _LOGGER.info("creating a PostgreSQL cluster in %s", self.data_dir)
        await self._run(
            "initdb",
            "-D",
            str(self.data_dir),
            "-U",
            SUPERUSER,
            "-E",
            "UTF8",
            "--no-locale",
            # Replaced by HBA (start: _secure) before the server ever listens.
            "--auth-local=peer",
            "--auth-host=reject",
        )
        with (self.data_dir / "postgresql.conf").open("a", encoding="utf-8") as conf:
            conf.write(
                f"\n# Written by arena: port and sockets.\ninclude_if_exists = '{SETTINGS_FILE}'\n"
            )

    def _needs_securing(self) -> bool:
        """Whether the superuser has no password of ours yet, or a pg_hba.conf rule trusts
        (a cluster an older version made)."""
        if not (self.data_dir / PASSWORD_FILE).exists():
            return True
        hba = self.data_dir / "pg_hba.conf"
        lines = hba.read_text(encoding="utf-8").splitlines() if hba.exists() else []
        return any("trust" in line.split("#", 1)[0].split() for line in lines)

    def _read_password(self) -> str:
        """The superuser's password from PASSWORD_FILE."""
        try:
            return (self.data_dir / PASSWORD_FILE).read_text(encoding="utf-8").strip()
        except OSError as err:
            raise ClusterError(f"cannot read {self.data_dir / PASSWORD_FILE}: {err}") from err

    async def _secure(self) -> None:
        """Give the superuser a password (kept in PASSWORD_FILE, owner-only) and write HBA.

        Runs with the server stopped: the password is set in single-user mode, which takes no
        connections. The file comes first and is reused, so a start cut short anywhere here
        ends the same at the next one.
        """
        path = self.data_dir / PASSWORD_FILE
        password = path.read_text(encoding="utf-8").strip() if path.exists() else ""
        if not password:
            password = secrets.token_urlsafe(32)  # [A-Za-z0-9_-]: safe in an SQL literal
            partial = path.with_suffix(".new")
            fd = os.open(partial, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            with os.fdopen(fd, "w", encoding="utf-8") as handle:
                handle.write(password + "\n")
            self._give_to_server(partial)
            partial.replace(path)
        path.chmod(0o600)
        _LOGGER.info("setting the PostgreSQL superuser's password (%s)", path)
        await self._run(
            "postgres",
            "--single",
            "-D",
            str(self.data_dir),
            "-c",
            "password_encryption=scram-sha-256",
            "postgres",
            stdin=f"ALTER ROLE {SUPERUSER} PASSWORD '{password}';\n".encode(),
        )
        self._write_config("pg_hba.conf", HBA)

    def _recorded_port(self) -> int | None:
        """The port of the previous start, from arena.conf."""
        path = self.data_dir / SETTINGS_FILE
        if not path.exists():
            return None
        match = re.search(r"^port = (\d+)$", path.read_text(encoding="utf-8"), re.MULTILINE)
        return int(match.group(1)) if match else None

    def _write_settings(self, port: int) -> None:
        """Listen on loopback at `port` and on a socket in the data directory."""
        self._write_config(
            SETTINGS_FILE,
            "# Written by arena at every start; put your own settings in postgresql.conf.\n"
            "listen_addresses = '127.0.0.1'\n"
            f"port = {port}\n"
            f"unix_socket_directories = {_conf_quote(str(self.data_dir))}\n"
            "unix_socket_permissions = 0700\n"
            "password_encryption = 'scram-sha-256'\n",
        )

    async def _adopt_or_clear(self) -> bool:
        """Adopt a live server of this directory, or clear what a killed one left behind."""
        record = procs.read_pidfile(self.data_dir)
        if record is not None and record[1] is not None and procs.serves(record[0], self.data_dir):
            _LOGGER.warning("adopting PostgreSQL (pid %d) running in %s", record[0], self.data_dir)
            self.port = record[1]
            return True
        # Backends of a killed postmaster may still be attached to its shared memory; they exit
        # on their own when they notice, and must be gone before the pid file interlock goes.
        orphans = procs.servers_in(self.data_dir)
        if orphans:
            _LOGGER.warning("waiting for %d orphaned postgres process(es) to exit", len(orphans))
            if not await procs.wait_gone(orphans, within=5.0):
                for pid in orphans:
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(pid, signal.SIGKILL)
                await procs.wait_gone(orphans, within=5.0)
        if record is not None:
            _LOGGER.warning(
                "removing stale postmaster.pid (pid %d) in %s", record[0], self.data_dir
            )
            (self.data_dir / "postmaster.pid").unlink(missing_ok=True)
        # Socket lock files name the old postmaster too; postgres counts an unreaped (zombie)
        # PID as alive and would refuse the port.
        for lock in self.data_dir.glob(".s.PGSQL.*.lock"):
            owner = procs.read_pidfile_at(lock)
            if owner is None or not procs.serves(owner, self.data_dir):
                lock.unlink(missing_ok=True)
                lock.with_suffix("").unlink(missing_ok=True)
        return False

    def _rotate_log(self) -> Path:
        """The server log path, after moving an oversized log aside."""
        log = self.data_dir / LOG_FILE
        if log.exists() and log.stat().st_size > LOG_ROTATE_BYTES:
            log.replace(log.with_suffix(".log.1"))
        return log

    async def _start_server(self) -> None:
        """`pg_ctl start -w` on the recorded port (or a free one); retry once if it is taken."""
        port = self._recorded_port()
        for attempt in range(2):
            if port is None or not procs.port_is_free(port):
                port = procs.free_port()
            self._write_settings(port)
            log = self._rotate_log()
            started = time.monotonic()
            try:
                await self._run(
                    "pg_ctl", "-D", str(self.data_dir), "-l", str(log), "-w", "-t", "60", "start"
                )
            except ClusterError as err:
                tail = procs.log_tail(log)
                if attempt == 0 and "could not bind" in tail:
                    port = None
                    continue
                raise ClusterError(f"{err}\nserver log ({log}):\n{tail}") from None
            self.port = port
            _LOGGER.debug("pg_ctl start took %.2f s", time.monotonic() - started)
            return

    async def _ensure_database(self) -> None:
        try:
            conn = await asyncpg.connect(self.dsn("postgres"), timeout=10)
        except (OSError, asyncpg.PostgresError) as err:
            log = procs.log_tail(self.data_dir / LOG_FILE)
            raise ClusterError(f"the server started but refuses connections: {err}\n{log}") from err
        try:
            exists = await conn.fetchval(
                "SELECT 1 FROM pg_database WHERE datname = $1", self.database
            )
            if not exists:
                ident = '"' + self.database.replace('"', '""') + '"'
                await conn.execute(f"CREATE DATABASE {ident}")
        finally:
            await conn.close()
