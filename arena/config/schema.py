"""The arena.toml schema: each key declared once, as a field of a frozen config table.

A table is a dataclass made by `config_table`; each of its fields is declared with `setting` or
`required`, which give the key its kind (type and bounds), default, doc string and whether it is a
secret. From those declarations come the loader (`read_table`), the environment variable of every
key (`env_keys`), and the configuration reference in docs/configuration.md (`arena.config.docs`).
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar, cast, dataclass_transform, overload

from arena.config.tables import REQUIRED, Required, Section, fail

T = TypeVar("T")
D = TypeVar("D")
C = TypeVar("C")

_META = "arena.config"


@dataclass(frozen=True)
class Context:
    """What a kind's bounds may depend on: the id count of the marker dictionary in use."""

    id_count: int = 1000


class Kind(Generic[T]):
    """How one key's value is read and checked, and how the reference describes it."""

    type_name = "value"
    # The environment variable's text is a TOML value (`8080`, `true`, `[0, 0, 2, 1]`); text kinds
    # (strings, paths, choices) take it as it is.
    literal = True
    # Whether the key gets an environment variable (a table or an array of tables does not).
    scalar = True

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """The checked value of key `name` in `sec`, `default` when absent (REQUIRED: an error)."""
        raise NotImplementedError

    def bounds(self) -> str:
        """The bounds in the reference, e.g. `1..65535`; empty when there are none."""
        return ""

    def show(self, value: object) -> str:
        """A default as the reference writes it (TOML syntax)."""
        return _toml(value)

    def subtable(self) -> type | None:
        """The config table of a table kind, whose keys the reference lists under it."""
        return None


def _toml(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str | Path):
        return '"' + str(value).replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}" if "e" not in f"{value:g}" else repr(value)
    return str(value)


class Text(Kind[str]):
    """A string of min_len..max_len characters, which `check` may refuse (it returns why)."""

    type_name = "string"
    literal = False

    def __init__(
        self,
        min_len: int = 0,
        max_len: int = 4096,
        *,
        check: Callable[[str], str | None] | None = None,
        shown: str = "",
    ) -> None:
        """A string kind; `shown` describes what `check` accepts in the reference."""
        self.min_len, self.max_len, self.check, self.shown = min_len, max_len, check, shown

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        value = sec.string(name, default, min_len=self.min_len, max_len=self.max_len)
        if self.check is not None and name in sec.data and isinstance(value, str):
            problem = self.check(value)
            if problem is not None:
                fail(sec.key(name), problem)
        return value

    def bounds(self) -> str:
        """See Kind."""
        if self.shown:
            return self.shown
        if self.min_len and self.max_len != 4096:
            return f"{self.min_len}-{self.max_len} characters"
        return f"at least {self.min_len} characters" if self.min_len > 1 else ""


class Choice(Kind[str]):
    """One of a set of strings (given, or listed by a function when the set is large)."""

    type_name = "string"
    literal = False

    def __init__(self, options: tuple[str, ...] | Callable[[], tuple[str, ...]], shown: str = ""):
        """A choice kind; `shown` replaces the list of options in the reference."""
        self._options = options
        self.shown = shown

    def options(self) -> tuple[str, ...]:
        """The allowed strings."""
        return self._options() if callable(self._options) else self._options

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        return sec.choice(name, self.options(), cast(str | Required, default))

    def bounds(self) -> str:
        """See Kind."""
        return self.shown or "one of " + ", ".join(f"`{o}`" for o in self.options())


class Flag(Kind[bool]):
    """true or false."""

    type_name = "boolean"

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        return sec.boolean(name, cast(bool | Required, default))


class Integer(Kind[int]):
    """An integer in low..high."""

    type_name = "integer"

    def __init__(self, low: int | None = None, high: int | None = None) -> None:
        """An integer kind."""
        self.low, self.high = low, high

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        return sec.integer(name, default, low=self.low, high=self.high)

    def bounds(self) -> str:
        """See Kind."""
        if self.low is None and self.high is None:
            return ""
        return f"{self.low}..{self.high}"


class MarkerId(Kind[int]):
    """A marker id of the configured dictionary: 0..its size - 1."""

    type_name = "integer"

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        return sec.integer(name, default, low=0, high=ctx.id_count - 1)

    def bounds(self) -> str:
        """See Kind."""
        return "a marker id of `markers.dictionary`"


class MarkerIds(Kind[tuple[int, ...]]):
    """An array of distinct marker ids of the configured dictionary (at most `most`)."""

    type_name = "array of integers"

    def __init__(self, most: int = 64) -> None:
        """A kind for at most `most` ids."""
        self.most = most

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        if name not in sec.data:
            return default
        ids = sec.data[name]
        if not isinstance(ids, list) or not all(
            isinstance(i, int) and not isinstance(i, bool) for i in ids
        ):
            fail(sec.key(name), "must be a list of marker ids, like [20, 21, 22]")
        if len(ids) > self.most:
            fail(sec.key(name), f"has {len(ids)} ids, at most {self.most}")
        for i in ids:
            if not 0 <= i < ctx.id_count:
                fail(
                    sec.key(name),
                    f"{i} is not a marker id of the dictionary (0..{ctx.id_count - 1})",
                )
        repeated = sorted({i for i in ids if ids.count(i) > 1})
        if repeated:
            fail(sec.key(name), f"lists {repeated[0]} more than once")
        return tuple(ids)

    def bounds(self) -> str:
        """See Kind."""
        return f"at most {self.most} distinct marker ids of `markers.dictionary`"


class Number(Kind[float]):
    """A finite number (integers accepted) within optional bounds.

    `positive`: must be > 0. `low`/`high` are inclusive unless `open_range`, in which case
    `reason` says why a value outside is wrong; `above` replaces the message for a value above
    `high`.
    """

    type_name = "number"

    def __init__(
        self,
        low: float | None = None,
        high: float | None = None,
        *,
        positive: bool = False,
        open_range: bool = False,
        above: str = "",
        reason: str = "",
    ) -> None:
        """A number kind."""
        self.low, self.high, self.positive = low, high, positive
        self.open_range, self.above, self.reason = open_range, above, reason

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        value = sec.positive(name, default) if self.positive else sec.number(name, default)
        if name not in sec.data or not isinstance(value, float):
            return value  # an absent key's default
        low, high = self.low, self.high
        if self.open_range:
            if (low is not None and value <= low) or (high is not None and value >= high):
                fail(sec.key(name), f"{value:g} {self.reason}")
        elif high is not None and value > high:
            fail(sec.key(name), f"{value:g} {self.above or f'is outside {low:g}..{high:g}'}")
        elif low is not None and value < low:
            if high is None or self.above:
                fail(sec.key(name), f"{value:g} must be >= {low:g}")
            fail(sec.key(name), f"{value:g} is outside {low:g}..{high:g}")
        return value

    def bounds(self) -> str:
        """See Kind."""
        low, high = self.low, self.high
        if self.open_range:
            return f"{low:g} < x < {high:g}" if low is not None and high is not None else ""
        if low is not None and high is not None:
            return f"{low:g}..{high:g}"
        if low is not None:
            return f">= {low:g}"
        return "> 0" if self.positive else ""


class FilePath(Kind[Path]):
    """A path. A relative one counts from the config file's folder (from the working directory
    when it comes from a flag or an environment variable); with `of_file=False` it is kept as
    given, for the code to place (a recording folder inside the data dir)."""

    type_name = "path"
    literal = False

    def __init__(self, *, of_file: bool = True) -> None:
        """A path kind."""
        self.of_file = of_file

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        if self.of_file:
            return sec.path(name, default)
        if name not in sec.data:
            return default
        return Path(sec.string(name, min_len=1, max_len=1024)).expanduser()


class HostPort(Kind[tuple[str, int]]):
    """A `host:port` string."""

    type_name = "string"
    literal = False

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        return sec.host_port(name, default)

    def bounds(self) -> str:
        """See Kind."""
        return "`host:port`"

    def show(self, value: object) -> str:
        """See Kind."""
        host, port = cast(tuple[str, int], value)
        return _toml(f"{host}:{port}")


class Point(Kind[tuple[float, float]]):
    """`[x, y]`: two finite numbers."""

    type_name = "array of numbers"

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        return sec.numbers(name, 2, default)

    def bounds(self) -> str:
        """See Kind."""
        return "`[x, y]`"


class Rectangle(Kind[tuple[float, float, float, float]]):
    """`[x0, y0, x1, y1]` with x0 < x1 and y0 < y1 (metres)."""

    type_name = "array of numbers"

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        if name not in sec.data:
            return default
        return sec.rectangle(name)

    def bounds(self) -> str:
        """See Kind."""
        return "`[x0, y0, x1, y1]`, x0 < x1, y0 < y1"


class PortRange(Kind[tuple[int, int]]):
    """`[first, last]`: an ascending range of ports within 1024..65535."""

    type_name = "array of integers"

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        return sec.port_range(name, cast(tuple[int, int], default))

    def bounds(self) -> str:
        """See Kind."""
        return "`[first, last]` within 1024..65535"


class HostNames(Kind[tuple[str, ...]]):
    """An array of host names, kept lower-case."""

    type_name = "array of strings"

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        if name not in sec.data:
            return default
        hosts = sec.data[name]
        if not isinstance(hosts, list) or not all(
            isinstance(h, str) and 0 < len(h) <= 253 and h.strip() == h for h in hosts
        ):
            fail(sec.key(name), 'must be a list of host names, like ["arena.local"]')
        return tuple(h.lower() for h in hosts)


class Table(Kind[C]):
    """A sub-table whose keys are the fields of the config table `cls`."""

    type_name = "table"
    scalar = False

    def __init__(self, cls: type[C]) -> None:
        """A table kind."""
        self.cls = cls

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        if name not in sec.data and not isinstance(default, type(REQUIRED)):
            return default
        return read_table(self.cls, sec.section(name, required=True), ctx)

    def subtable(self) -> type | None:
        """See Kind."""
        return self.cls


class TableList(Kind[tuple[C, ...]]):
    """An array of tables (`[[name]]`), each of the config table `cls`."""

    type_name = "array of tables"
    scalar = False

    def __init__(self, cls: type[C]) -> None:
        """An array-of-tables kind."""
        self.cls = cls

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        return tuple(read_table(self.cls, t, ctx) for t in sec.table_list(name))

    def show(self, value: object) -> str:
        """See Kind."""
        return "none"

    def subtable(self) -> type | None:
        """See Kind."""
        return self.cls


class Extent(Kind[tuple[float, float, float, float]]):
    """A table `{ x_min, y_min, x_max, y_max }` (the fields of `cls`) as a tuple, max > min."""

    type_name = "table"
    scalar = False

    def __init__(self, cls: type) -> None:
        """An extent kind."""
        self.cls = cls

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        if name not in sec.data and not isinstance(default, type(REQUIRED)):
            return default
        table = sec.section(name, required=True)
        box: object = read_table(self.cls, table, ctx)
        x_min, y_min, x_max, y_max = (getattr(box, k) for k in ("x_min", "y_min", "x_max", "y_max"))
        if x_max <= x_min:
            fail(table.key("x_max"), f"{x_max:g} must exceed x_min {x_min:g}")
        if y_max <= y_min:
            fail(table.key("y_max"), f"{y_max:g} must exceed y_min {y_min:g}")
        return (x_min, y_min, x_max, y_max)

    def show(self, value: object) -> str:
        """See Kind."""
        x_min, y_min, x_max, y_max = cast(tuple[float, float, float, float], value)
        return f"{{ x_min = {x_min:g}, y_min = {y_min:g}, x_max = {x_max:g}, y_max = {y_max:g} }}"

    def subtable(self) -> type | None:
        """See Kind."""
        return self.cls


class Size(Kind[tuple[float, float]]):
    """A positive number (both sides the same) or an array of two positive numbers."""

    type_name = "number or array"

    def read(self, sec: Section, name: str, default: object, ctx: Context) -> object:
        """See Kind."""
        if name not in sec.data:
            return sec.positive(name, default)  # REQUIRED: "is required"; otherwise the default
        if isinstance(sec.data[name], list):
            x, y = sec.numbers(name, 2)
            if min(x, y) <= 0:
                fail(sec.key(name), "both sides must be positive")
            return (x, y)
        side = sec.positive(name)
        return (side, side)

    def bounds(self) -> str:
        """See Kind."""
        return "> 0"


@dataclass(frozen=True)
class Key:
    """One key's declaration: what the loader, the environment and the reference know of it."""

    name: str
    kind: Kind[Any]
    default: object  # REQUIRED when the key must be given
    doc: str
    secret: bool = False
    default_doc: str = ""  # the reference's words for a default computed from other keys
    env: str = ""  # the environment variable's name, when not the derived one


@overload
def setting(
    kind: Kind[T],
    *,
    default: D,
    doc: str,
    secret: bool = ...,
    default_doc: str = ...,
    env: str = ...,
) -> T | D: ...
@overload
def setting(
    kind: Kind[T],
    *,
    default_factory: Callable[[], T],
    doc: str,
    secret: bool = ...,
    default_doc: str = ...,
    env: str = ...,
) -> T: ...
def setting(
    kind: Kind[T],
    *,
    default: object = dataclasses.MISSING,
    default_factory: Callable[[], T] | None = None,
    doc: str,
    secret: bool = False,
    default_doc: str = "",
    env: str = "",
) -> object:
    """Declare a key with a default (`default`, or `default_factory` for a table's)."""
    if default_factory is not None:
        key = Key("", kind, default_factory(), doc, secret, default_doc, env)
        return dataclasses.field(
            default_factory=default_factory, repr=not secret, metadata={_META: key}
        )
    key = Key("", kind, default, doc, secret, default_doc, env)
    return dataclasses.field(default=default, repr=not secret, metadata={_META: key})


def required(kind: Kind[T], *, doc: str, secret: bool = False, default_doc: str = "") -> T:
    """Declare a key that must be given (unless the loader computes it: see `default_doc`)."""
    key = Key("", kind, REQUIRED, doc, secret, default_doc)
    return cast(T, dataclasses.field(repr=not secret, metadata={_META: key}))


@dataclass_transform(
    frozen_default=True,
    kw_only_default=True,
    field_specifiers=(setting, required, dataclasses.field),
)
def config_table(cls: type[C]) -> type[C]:
    """Make `cls` a frozen dataclass whose `setting`/`required` fields are arena.toml keys
    (keyword-only, so that the fields keep the order of the reference)."""
    return dataclass(frozen=True, kw_only=True)(cls)


def keys_of(cls: type) -> tuple[Key, ...]:
    """The declared keys of a config table, in declaration order."""
    return tuple(
        dataclasses.replace(f.metadata[_META], name=f.name)
        for f in dataclasses.fields(cls)
        if _META in f.metadata
    )


def read_table(
    cls: type[C], sec: Section, ctx: Context, defaults: Mapping[str, object] | None = None
) -> C:
    """The config table `cls` read from `sec`: unknown keys are errors, each key checked by its
    kind. `defaults` gives the keys whose default the loader computes (`default_doc`)."""
    keys = keys_of(cls)
    sec.only(*(k.name for k in keys))
    computed = defaults or {}
    values = {k.name: k.kind.read(sec, k.name, computed.get(k.name, k.default), ctx) for k in keys}
    return cls(**values)


def env_name(path: str, key: Key) -> str:
    """The environment variable of the key at dotted `path`: ARENA_ and the path, upper-cased."""
    return key.env or "ARENA_" + path.replace(".", "_").upper()


def env_keys(top_level: Mapping[str, Kind[Any]]) -> Iterator[tuple[str, str, Key]]:
    """(dotted key, variable, key) for every key with an environment variable: the scalar keys
    of the top-level tables (not those of arrays of tables such as [[robots]])."""
    for table, kind in top_level.items():
        cls = kind.subtable()
        if cls is None or isinstance(kind, TableList):
            continue
        for key in keys_of(cls):
            if key.kind.scalar:
                dotted = f"{table}.{key.name}"
                yield dotted, env_name(dotted, key), key


def text_value(key: Key, text: str, where: str) -> object:
    """An environment variable's or a flag's text as the TOML value the key's kind reads."""
    if not key.kind.literal:
        return text
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        shown = "its value" if key.secret else repr(text[:40])
        fail(where, f"{shown} is not {_article(key.kind.type_name)}")


def _article(type_name: str) -> str:
    """'an integer', 'a number', 'an array of numbers'."""
    if type_name == "boolean":
        return "true or false"
    return ("an " if type_name[0] in "aeiou" else "a ") + type_name
