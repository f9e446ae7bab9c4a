"""Mission files: goal paths for several agents from CSV, JSON or Excel, validated where they enter.

CSV and Excel (first sheet): a header row with `agent`, `x`, `y` and optionally `t`, then one row
per point, in order per agent. JSON: `{"agents": {"<agent>": [[x, y] or [x, y, t], ...]}}`. An
agent is its `agent_id` or its robot name. Errors name the file, the row and the reason.

A file is untrusted: `FileLimits` are checked before the work they bound (the file's size first; a
workbook's declared uncompressed sizes before anything is inflated and its declared dimensions
before a row is read), and rows and cells are counted as they are read. The server runs all of this
in a worker process it kills past the time limit (arena.missions.parsing).
"""

from __future__ import annotations

import csv
import io
import json
import zipfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from arena.config import MissionsConfig
from arena.model.numbers import NotANumberError, NumberError, finite_number

MAX_POINTS = 10_000  # per agent, as the microcontroller API keeps them
COLUMNS = ("agent", "x", "y", "t")
MAX_COLUMNS = 16  # a row's cells past this column are not read
MAX_ZIP_MEMBERS = 256  # a mission workbook has about ten


@dataclass(frozen=True)
class FileLimits:
    """What a mission file may cost to read (the `[missions] max_file_*` keys)."""

    max_bytes: int
    max_unzipped_bytes: int  # a workbook's members, each and in all
    max_rows: int  # rows read, blank ones included
    max_cells: int  # a sheet's declared rows x columns
    timeout_s: float  # a parse running longer is abandoned


def file_limits(missions: MissionsConfig) -> FileLimits:
    """The limits the `[missions]` keys set."""
    return FileLimits(
        max_bytes=missions.max_file_bytes,
        max_unzipped_bytes=missions.max_file_unzipped_bytes,
        max_rows=missions.max_file_rows,
        max_cells=missions.max_file_cells,
        timeout_s=missions.parse_timeout_s,
    )


DEFAULT_LIMITS = file_limits(MissionsConfig())


def too_large(name: str, limits: FileLimits) -> str:
    """The refusal of a file over `limits.max_bytes`."""
    return f"{name}: larger than {_size(limits.max_bytes)} (missions.max_file_bytes)"


def _size(n: int) -> str:
    """A byte count in words."""
    return f"{n / (1024 * 1024):g} MiB" if n >= 1024 * 1024 else f"{n / 1024:g} KiB"


class MissionFileError(ValueError):
    """A mission file that cannot be used; the message names the file, row and reason."""


@dataclass(frozen=True)
class Waypoint:
    """A goal point in world metres, optionally with the time (s from the start) to be there."""

    x: float
    y: float
    t: float | None = None


@dataclass(frozen=True)
class Area:
    """The floor rectangle goal points must lie in (world metres)."""

    x0: float
    y0: float
    x1: float
    y1: float

    def contains(self, x: float, y: float) -> bool:
        """Whether (x, y) is inside (edges included)."""
        return self.x0 <= x <= self.x1 and self.y0 <= y <= self.y1

    def __str__(self) -> str:
        """`[x0, x1] x [y0, y1] m`."""
        return f"[{self.x0:g}, {self.x1:g}] x [{self.y0:g}, {self.y1:g}] m"


@dataclass(frozen=True)
class MissionPlan:
    """Validated goal paths per agent id, and where they came from."""

    source: str
    paths: Mapping[int, tuple[Waypoint, ...]]

    @property
    def timed(self) -> bool:
        """Whether the paths carry times (followed on schedule)."""
        return any(p[0].t is not None for p in self.paths.values() if p)


@dataclass(frozen=True)
class _Row:
    """One raw point as read: where it was (for errors), the agent and the coordinates."""

    where: str
    agent: Any
    x: Any
    y: Any
    t: Any


SUFFIXES = (".csv", ".json", ".xlsx")


def check_format(name: str) -> None:
    """Refuse a file name whose suffix is no mission format."""
    suffix = Path(name).suffix.lower()
    if suffix not in SUFFIXES:
        raise MissionFileError(f"{name}: unknown format {suffix!r} (use .csv, .json or .xlsx)")


def load_mission(
    name: str,
    data: bytes,
    agents: Mapping[str, int],
    area: Area | None,
    limits: FileLimits = DEFAULT_LIMITS,
) -> MissionPlan:
    """Parse and validate mission file `name` (its suffix picks the format: .csv, .json, .xlsx).

    `agents` maps every accepted agent reference (robot name, and agent id as text) to the id.
    Runs in the caller's process without a time limit: the server calls it through
    arena.missions.parsing.
    """
    check_format(name)
    if len(data) > limits.max_bytes:
        raise MissionFileError(too_large(name, limits))
    suffix = Path(name).suffix.lower()
    if suffix == ".csv":
        rows = _csv_rows(name, data, limits)
    elif suffix == ".json":
        rows = _json_rows(name, data, limits)
    else:
        rows = _xlsx_rows(name, data, limits)
    return _validate(name, rows, agents, area)


def read_mission_file(
    path: Path, agents: Mapping[str, int], area: Area | None, limits: FileLimits = DEFAULT_LIMITS
) -> MissionPlan:
    """`load_mission` for a file on disk (the error names the file if it cannot be read)."""
    try:
        with path.open("rb") as handle:
            data = handle.read(limits.max_bytes + 1)
    except OSError as err:
        raise MissionFileError(f"{path.name}: cannot be read: {err.strerror}") from None
    return load_mission(path.name, data, agents, area, limits)


def _header(name: str, cells: Sequence[Any]) -> dict[str, int]:
    """Column positions from a header row; refuses unknown, repeated or missing columns."""
    columns: dict[str, int] = {}
    for index, cell in enumerate(cells):
        label = str(cell).strip().lower() if cell is not None else ""
        if not label:
            continue
        if label not in COLUMNS:
            raise MissionFileError(f"{name}: row 1: unknown column {label!r} (use agent, x, y, t)")
        if label in columns:
            raise MissionFileError(f"{name}: row 1: column {label!r} appears twice")
        columns[label] = index
    missing = [c for c in ("agent", "x", "y") if c not in columns]
    if missing:
        raise MissionFileError(f"{name}: row 1: missing column(s) {', '.join(missing)}")
    return columns


def _table_rows(name: str, table: Iterable[Sequence[Any]], limits: FileLimits) -> list[_Row]:
    """Rows of a header-first table (CSV or a sheet), blank rows skipped, numbered from 1."""
    rows: list[_Row] = []
    columns: dict[str, int] | None = None
    for number, cells in enumerate(table, start=1):
        if number > limits.max_rows:
            raise MissionFileError(
                f"{name}: more than {limits.max_rows} rows (missions.max_file_rows)"
            )
        if all(c is None or str(c).strip() == "" for c in cells[:MAX_COLUMNS]):
            continue
        if columns is None:
            columns = _header(name, cells[:MAX_COLUMNS])
            continue
        agent, x, y, t = (_cell(cells, columns.get(c)) for c in COLUMNS)
        rows.append(_Row(f"row {number}", agent, x, y, t))
    if columns is None:
        raise MissionFileError(f"{name}: empty (expected a header row agent, x, y[, t])")
    return rows


def _cell(cells: Sequence[Any], index: int | None) -> Any:
    """The value at `index` of a row, None if the column is absent or the row short."""
    return cells[index] if index is not None and index < len(cells) else None


def _csv_rows(name: str, data: bytes, limits: FileLimits) -> list[_Row]:
    """Rows of a CSV file (UTF-8, a BOM allowed; comma, semicolon or tab separated)."""
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise MissionFileError(f"{name}: not UTF-8 (byte {err.start})") from None
    try:
        dialect: type[csv.Dialect] | csv.Dialect = csv.Sniffer().sniff(text[:2048], ",;\t")
    except csv.Error:
        dialect = csv.excel
    try:
        return _table_rows(name, csv.reader(io.StringIO(text), dialect), limits)
    except csv.Error as err:
        raise MissionFileError(f"{name}: not valid CSV: {err}") from None


def _check_zip(name: str, data: bytes, limits: FileLimits) -> None:
    """Refuse a workbook by what its zip directory declares, before anything is inflated.

    zipfile never inflates a member past the size its directory declares (it stops there and
    checks the CRC), so the declared sizes bound the work.
    """
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            members = archive.infolist()
    except (zipfile.BadZipFile, ValueError, OSError):
        raise MissionFileError(f"{name}: not an Excel .xlsx workbook (not a zip file)") from None
    if len(members) > MAX_ZIP_MEMBERS:
        raise MissionFileError(
            f"{name}: {len(members)} files in the workbook's zip (at most {MAX_ZIP_MEMBERS})"
        )
    total = 0
    for member in members:
        total += member.file_size
        if member.file_size > limits.max_unzipped_bytes or total > limits.max_unzipped_bytes:
            raise MissionFileError(
                f"{name}: unpacks to more than {_size(limits.max_unzipped_bytes)} "
                "(missions.max_file_unzipped_bytes)"
            )


def _check_dimensions(name: str, sheet: Any, limits: FileLimits) -> None:
    """Refuse a sheet whose declared dimensions (`<dimension ref>`) are over the limits: openpyxl
    would make every declared cell, empty or not."""
    rows, columns = sheet.max_row or 0, sheet.max_column or 0
    if rows > limits.max_rows:
        raise MissionFileError(
            f"{name}: the sheet declares {rows} rows (at most {limits.max_rows}: "
            "missions.max_file_rows)"
        )
    if rows * columns > limits.max_cells:
        raise MissionFileError(
            f"{name}: the sheet declares {rows} x {columns} cells (at most {limits.max_cells}: "
            "missions.max_file_cells)"
        )


def _xlsx_rows(name: str, data: bytes, limits: FileLimits) -> list[_Row]:
    """Rows of the first sheet of an Excel workbook, numbered as Excel shows them."""
    from openpyxl import load_workbook

    _check_zip(name, data, limits)
    try:
        book = load_workbook(io.BytesIO(data), read_only=True, data_only=True)
    except Exception as err:  # whatever the XML parsers raise for a hostile file: a bad file
        raise MissionFileError(
            f"{name}: not a readable Excel .xlsx workbook ({_xml_reason(err)})"
        ) from None
    try:
        if not book.worksheets:
            raise MissionFileError(f"{name}: the workbook has no sheet")
        sheet = book.worksheets[0]
        _check_dimensions(name, sheet, limits)
        table = sheet.iter_rows(max_col=MAX_COLUMNS, values_only=True)
        return _table_rows(name, table, limits)
    except MissionFileError:
        raise
    except Exception as err:
        raise MissionFileError(
            f"{name}: the first sheet cannot be read ({_xml_reason(err)})"
        ) from None
    finally:
        book.close()


def _xml_reason(err: BaseException) -> str:
    """What was wrong with a workbook, in a few words (never a traceback); openpyxl wraps what
    the XML parser (defusedxml, when installed) raised."""
    chain: list[BaseException] = []
    cause: BaseException | None = err
    while cause is not None and len(chain) < 8:
        chain.append(cause)
        cause = cause.__cause__ or cause.__context__
    for link in chain:
        kind = type(link).__name__
        if "Entities" in kind or "DTD" in kind or "ExternalReference" in kind:
            return "XML entities and DTDs are refused"
    first = chain[-1]
    text = str(first).strip().splitlines()[0][:80] if str(first).strip() else ""
    return f"{type(first).__name__}: {text}" if text else type(first).__name__


def _json_rows(name: str, data: bytes, limits: FileLimits) -> list[_Row]:
    """Rows of a JSON mission: {"agents": {"<agent>": [[x, y(, t)], ...]}}."""
    try:
        document = json.loads(data.decode("utf-8-sig"))
    except UnicodeDecodeError:
        raise MissionFileError(f"{name}: not UTF-8") from None
    except (ValueError, RecursionError):
        raise MissionFileError(f"{name}: not valid JSON") from None
    agents = document.get("agents") if isinstance(document, dict) else None
    if not isinstance(agents, dict):
        raise MissionFileError(f'{name}: expected {{"agents": {{"<agent>": [[x, y], ...]}}}}')
    rows: list[_Row] = []
    for agent, points in agents.items():
        if not isinstance(points, list):
            raise MissionFileError(f"{name}: agent {agent}: expected a list of [x, y] points")
        for index, point in enumerate(points, start=1):
            where = f"agent {agent} point {index}"
            if not isinstance(point, list) or len(point) not in (2, 3):
                raise MissionFileError(f"{name}: {where}: expected [x, y] or [x, y, t]")
            t = point[2] if len(point) == 3 else None
            rows.append(_Row(where, agent, point[0], point[1], t))
            if len(rows) > limits.max_rows:
                raise MissionFileError(
                    f"{name}: more than {limits.max_rows} points (missions.max_file_rows)"
                )
    return rows


def _number(name: str, row: _Row, what: str, value: Any) -> float:
    """A finite number from a cell or JSON value, or an error naming the row."""
    if isinstance(value, bool):
        raise MissionFileError(f"{name}: {row.where}: {what} must be a number, not {value!r}")
    if isinstance(value, str):
        try:
            value = float(value.strip().replace(",", ".") if value.count(",") == 1 else value)
        except ValueError:
            raise MissionFileError(
                f"{name}: {row.where}: {what} must be a number, not {value[:20]!r}"
            ) from None
    try:
        return finite_number(value)
    except NotANumberError:
        raise MissionFileError(f"{name}: {row.where}: {what} is missing") from None
    except NumberError as err:
        raise MissionFileError(f"{name}: {row.where}: {what} {err}") from None


def _agent(name: str, row: _Row, agents: Mapping[str, int]) -> int:
    """The agent id a row refers to, or an error if no such agent exists."""
    raw = row.agent
    if isinstance(raw, float) and raw.is_integer():
        raw = int(raw)
    key = str(raw).strip() if raw is not None else ""
    if not key:
        raise MissionFileError(f"{name}: {row.where}: agent is missing")
    if key not in agents:
        known = ", ".join(sorted(agents))
        raise MissionFileError(f"{name}: {row.where}: unknown agent {key[:30]!r} (known: {known})")
    return agents[key]


def _validate(
    name: str, rows: list[_Row], agents: Mapping[str, int], area: Area | None
) -> MissionPlan:
    """Check every row and build the plan: agents exist, numbers finite, points inside `area`,
    times all or none per agent and strictly increasing."""
    paths: dict[int, list[Waypoint]] = {}
    timed: dict[int, bool] = {}
    for row in rows:
        agent = _agent(name, row, agents)
        x = _number(name, row, "x", row.x)
        y = _number(name, row, "y", row.y)
        blank_t = row.t is None or (isinstance(row.t, str) and not row.t.strip())
        t = None if blank_t else _number(name, row, "t", row.t)
        if area is not None and not area.contains(x, y):
            raise MissionFileError(
                f"{name}: {row.where}: point ({x:g}, {y:g}) is outside the arena {area}"
            )
        path = paths.setdefault(agent, [])
        if agent in timed and timed[agent] != (t is not None):
            raise MissionFileError(
                f"{name}: {row.where}: agent {agent} has times on some points only"
            )
        timed[agent] = t is not None
        if t is not None:
            if t < 0:
                raise MissionFileError(f"{name}: {row.where}: time {t:g} s is negative")
            if path and path[-1].t is not None and t <= path[-1].t:
                raise MissionFileError(
                    f"{name}: {row.where}: time {t:g} s does not increase "
                    f"(previous point {path[-1].t:g} s)"
                )
        if len(path) >= MAX_POINTS:
            raise MissionFileError(
                f"{name}: {row.where}: agent {agent} has over {MAX_POINTS} points"
            )
        path.append(Waypoint(x, y, t))
    if not paths:
        raise MissionFileError(f"{name}: no points")
    return MissionPlan(name, {agent: tuple(points) for agent, points in paths.items()})


def agent_references(robots: Iterable[tuple[str, int]]) -> dict[str, int]:
    """Every way a file may name an agent: its robot name and its agent id, both as text."""
    references: dict[str, int] = {}
    for robot, agent_id in robots:
        references[robot] = agent_id
        references[str(agent_id)] = agent_id
    return references
