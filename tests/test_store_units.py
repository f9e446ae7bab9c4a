"""Fast unit tests of the store's pure parts: validation, outbox lines, backoff, file checks."""

from __future__ import annotations

import asyncio
import logging
import os
import shutil
import uuid
from datetime import UTC, date, datetime, timedelta
from pathlib import Path

import asyncpg
import pytest

from arena.model.backoff import Backoff
from arena.store import binaries, procs
from arena.store.errors import ClusterError, MigrationError, is_transient
from arena.store.migrations import SQL_DIR, check_known, load_migrations
from arena.store.models import GameResult, validate_nickname
from arena.store.outbox import Outbox, OutboxEntry, decode_entry, encode_entry
from arena.store.service import Store, local_midnight
from tests.pg import make_temp_root

T0 = datetime(2026, 5, 1, 12, 0, tzinfo=UTC)


def result(**overrides) -> GameResult:
    """A valid game result with some fields replaced."""
    fields = dict(
        id=uuid.uuid4(),
        started_at=T0,
        ended_at=T0 + timedelta(minutes=5),
        players=2,
        rounds_reached=4,
        score=1200,
        robots=("ide1202", "ide1203"),
    )
    fields.update(overrides)
    return GameResult(**fields)


@pytest.mark.parametrize(
    ("raw", "expected"),
    [
        ("  Ada  ", "Ada"),
        ("x" * 24, "x" * 24),
        ("Zoë 🧟", "Zoë 🧟"),
        ("x'); DROP TABLE games;--", "x'); DROP TABLE games;--"),
        ("Zoe\u0308", "Zoë"),  # NFC: combining diaeresis counts as one character
    ],
)
def test_valid_nicknames_are_trimmed_and_normalized(raw: str, expected: str) -> None:
    assert validate_nickname(raw) == expected


@pytest.mark.parametrize(
    ("raw", "reason"),
    [
        ("", "empty"),
        ("   \t ", "empty"),
        ("x" * 25, "25 characters"),
        ("a\nb", "U+000A"),
        ("nul\x00byte", "U+0000"),
        ("esc\x1b[31m", "U+001B"),
        ("evil\u202eflip", "U+202E"),
        ("line\u2028sep", "U+2028"),
        (42, "must be a string"),
    ],
)
def test_invalid_nicknames_say_why(raw: object, reason: str) -> None:
    with pytest.raises(ValueError, match=reason.replace("+", r"\+").replace("[", r"\[")):
        validate_nickname(raw)


@pytest.mark.parametrize(
    ("overrides", "reason"),
    [
        ({"players": 0}, "players: 0 is outside 1..10"),
        ({"players": 11}, "players: 11"),
        ({"players": True}, "players must be an integer"),
        ({"score": -1}, "score: -1"),
        ({"score": 2**31}, "score"),
        ({"rounds_reached": -3}, "rounds_reached"),
        ({"ended_at": T0 - timedelta(seconds=1)}, "before started_at"),
        ({"started_at": datetime(2026, 5, 1)}, "timezone-aware"),
        ({"id": "not-a-uuid"}, "UUID"),
        ({"robots": ["a"]}, "tuple"),
        ({"robots": ("",)}, "non-empty"),
    ],
)
def test_game_result_rejects_what_the_database_would(overrides: dict, reason: str) -> None:
    with pytest.raises(ValueError, match=reason.replace("(", r"\(")):
        result(**overrides)


def test_outbox_line_round_trips() -> None:
    entry = OutboxEntry(result(robots=("ide1202",)), "Zoë")
    line = encode_entry(entry)
    assert "\n" not in line
    assert decode_entry(line) == entry
    assert decode_entry(encode_entry(OutboxEntry(result()))).nickname is None


@pytest.mark.parametrize(
    ("line", "reason"),
    [
        ('{"v":1,"id":', "not JSON"),
        ("[1,2]", "not a version 1"),
        ('{"v":2}', "not a version 1"),
        ('{"v":1,"robots":[]}', "missing or mistyped"),
        ('{"v":1,"robots":"ab"}', "robots is not a list"),
    ],
)
def test_corrupt_outbox_lines_are_rejected_with_a_reason(line: str, reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        decode_entry(line)


def test_outbox_line_with_bad_values_is_rejected() -> None:
    good = encode_entry(OutboxEntry(result(), "Ada"))
    with pytest.raises(ValueError, match="players"):
        decode_entry(good.replace('"players":2', '"players":99'))
    with pytest.raises(ValueError, match="U\\+000A"):
        decode_entry(good.replace('"Ada"', '"A\\nda"'))


def test_backoff_doubles_up_to_the_cap_and_resets() -> None:
    backoff = Backoff(0.5, 4.0)
    assert [backoff.next_delay() for _ in range(6)] == [0.5, 1.0, 2.0, 4.0, 4.0, 4.0]
    backoff.reset()
    assert backoff.next_delay() == 0.5
    with pytest.raises(ValueError):
        Backoff(0.0, 1.0)


def test_local_midnight_is_the_start_of_the_local_day() -> None:
    midnight = local_midnight(date(2026, 3, 29))
    assert midnight.utcoffset() is not None
    local = midnight.astimezone()
    assert (local.year, local.month, local.day, local.hour, local.minute) == (2026, 3, 29, 0, 0)


def test_transient_errors_are_told_apart_from_bad_statements() -> None:
    assert is_transient(ConnectionRefusedError())
    assert is_transient(TimeoutError())
    assert is_transient(asyncpg.exceptions.ConnectionDoesNotExistError("gone"))
    assert is_transient(asyncpg.exceptions.AdminShutdownError("shutting down"))
    assert is_transient(asyncpg.exceptions.CannotConnectNowError("starting up"))
    # What releasing a connection that broke mid-query raises when PostgreSQL stops under it.
    assert is_transient(asyncpg.InternalClientError("cannot switch to state 15; another operation"))
    assert not is_transient(asyncpg.exceptions.CheckViolationError("check"))
    assert not is_transient(asyncpg.exceptions.InvalidCatalogNameError("no database"))
    assert not is_transient(MigrationError("unknown"))


def test_shipped_migrations_load_in_order() -> None:
    migrations = load_migrations(SQL_DIR)
    assert (migrations[0].version, migrations[0].name) == (1, "init")
    assert "CREATE TABLE games" in migrations[0].sql


@pytest.mark.parametrize(
    ("files", "reason"),
    [
        (["001_a.sql", "003_c.sql"], "without gaps"),
        (["001_a.sql", "001_b.sql"], "without gaps or duplicates"),
        (["1_a.sql"], "NNN_lower_case_name"),
        (["001_Bad-Name.sql"], "NNN_lower_case_name"),
    ],
)
def test_bad_migration_directories_are_refused(tmp_path: Path, files: list, reason: str) -> None:
    for name in files:
        (tmp_path / name).write_text("SELECT 1;")
    with pytest.raises(MigrationError, match=reason):
        load_migrations(tmp_path)


def test_unknown_or_renamed_applied_migration_is_refused(tmp_path: Path) -> None:
    (tmp_path / "001_init.sql").write_text("SELECT 1;")
    known = load_migrations(tmp_path)
    check_known({1: "init"}, known)
    with pytest.raises(MigrationError, match="002_extra, which this code does not know"):
        check_known({1: "init", 2: "extra"}, known)
    with pytest.raises(MigrationError, match="001_other"):
        check_known({1: "other"}, known)


def test_packaged_bindirs_newest_version_first(tmp_path: Path) -> None:
    for version in ("9.6", "15", "16", "13"):
        (tmp_path / version / "bin").mkdir(parents=True)
    found = [p.parent.name for p in binaries.packaged_bindirs(tmp_path)]
    assert found == ["16", "15", "13", "9.6"]


def test_has_programs_needs_all_three_executables(tmp_path: Path) -> None:
    for name in ("initdb", "pg_ctl"):
        (tmp_path / name).write_text("#!/bin/sh\n")
        (tmp_path / name).chmod(0o755)
    assert not binaries.has_programs(tmp_path)
    (tmp_path / "postgres").write_text("#!/bin/sh\n")
    assert not binaries.has_programs(tmp_path)  # not executable
    (tmp_path / "postgres").chmod(0o755)
    assert binaries.has_programs(tmp_path)


def test_untraversable_parent_is_named_with_the_fix() -> None:
    tmp_path = make_temp_root("arena-perm-")
    other = binaries.RunAs("someone", uid=os.geteuid() + 4242, gid=4242, groups=frozenset({4242}))
    locked = tmp_path / "home"
    data_dir = locked / "checkout" / ".arena" / "postgres"
    data_dir.parent.mkdir(parents=True)
    locked.chmod(0o700)
    try:
        with pytest.raises(ClusterError) as caught:
            binaries.check_parents_traversable(data_dir, other)
        message = str(caught.value)
        assert f"cannot enter {locked} (mode drwx------)" in message
        assert f"chmod o+x {locked}" in message
        locked.chmod(0o701)
        binaries.check_parents_traversable(data_dir, other)
    finally:
        shutil.rmtree(tmp_path)


async def test_no_server_binaries_names_the_debian_package(tmp_path: Path) -> None:
    with pytest.raises(ClusterError, match=r"install Debian's `postgresql` package"):
        await binaries.find_bindir(packaged_root=tmp_path, search_path=str(tmp_path))


async def test_outbox_flush_keeps_entries_added_meanwhile_and_stops_on_outage(
    tmp_path: Path,
) -> None:
    path = tmp_path / "outbox.jsonl"
    outbox = await Outbox.load(path)
    first, second, third, late = (OutboxEntry(result(score=s)) for s in (1, 2, 3, 4))
    for entry in (first, second, third):
        await outbox.append(entry)
    written: list[OutboxEntry] = []

    async def write(entry: OutboxEntry) -> None:
        if entry is first:
            await outbox.append(late)  # a game ends while the flush is under way
        if entry is third:
            raise ConnectionResetError("database went away again")
        written.append(entry)

    with pytest.raises(ConnectionResetError):
        await outbox.flush(write)
    assert written == [first, second]
    assert outbox.entries == [third, late]
    reloaded = await Outbox.load(path)  # what a restart would find on disk
    assert reloaded.entries == [third, late]
    assert not path.with_name("outbox.jsonl.tmp").exists()


def test_the_postmaster_state_comes_from_line_8_of_its_pid_file(tmp_path: Path) -> None:
    assert procs.pidfile_status(tmp_path) is None  # no pid file
    head = "4242\n/data\n1734200000\n5432\n/data\n127.0.0.1\n  1234   5678\n"
    (tmp_path / "postmaster.pid").write_text(head + "stopping\n")
    assert procs.pidfile_status(tmp_path) == "stopping"
    (tmp_path / "postmaster.pid").write_text(head + "ready   \n")
    assert procs.pidfile_status(tmp_path) == "ready"
    (tmp_path / "postmaster.pid").write_text(head)  # written before the state line
    assert procs.pidfile_status(tmp_path) is None


async def test_one_late_status_answer_is_not_a_lost_database(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    store = Store(None, await Outbox.load(tmp_path / "outbox"), None, Backoff(), SQL_DIR)  # type: ignore[arg-type]
    # ok; one late answer (confirmed ok); lost (confirmed); still lost; back.
    answers = ["ok", "down", "ok", "down", "down", "down", "ok"]
    asked = asyncio.Event()

    async def status() -> str:
        if not answers:
            asked.set()
            await asyncio.Event().wait()
        return answers.pop(0)

    store.database_status = status  # type: ignore[method-assign]
    with caplog.at_level(logging.INFO, logger="arena.store.service"):
        watch = asyncio.create_task(store._watch(interval_s=0.0, confirm_s=0.0))
        await asyncio.wait_for(asked.wait(), 5)
        watch.cancel()
    said = [(r.levelname, r.getMessage()) for r in caplog.records]
    assert said == [
        ("ERROR", "database went away: the server at the configured URL does not answer"),
        ("WARNING", "database is reachable again"),
    ]
    assert store.reachable is True
