"""Typed, path-aware readers for TOML tables; the building blocks of the arena.toml loader."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any, Literal, NoReturn, TypeVar

from arena.model.numbers import NotANumberError, NumberError, finite_number


class _Required(Enum):
    """The type of `REQUIRED`."""

    REQUIRED = "required"


REQUIRED = _Required.REQUIRED
"""Default meaning: the key must be present."""
Required = Literal[_Required.REQUIRED]
D = TypeVar("D")  # the type of a reader's default: what it returns for an absent key


class ConfigError(ValueError):
    """A config problem, already formatted as `file: key.path: reason`."""


def fail(where: str, reason: str) -> NoReturn:
    """Raise a ConfigError for the key path `where` (which starts with the file name)."""
    raise ConfigError(f"{where}: {reason}")


def _type_name(value: Any) -> str:
    """Describe a TOML value's type for error messages, e.g. 'an integer'."""
    return {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "an array",
        dict: "a table",
    }.get(type(value), type(value).__name__)


@dataclass
class Section:
    """One TOML table plus where it is (file name and key path) for error messages.

    `labels` names the keys whose value came from elsewhere than the file (an environment
    variable, a command-line flag): an error about one of them names that instead.
    """

    data: dict[str, Any]
    file: str
    prefix: str
    base_dir: Path
    labels: dict[str, str] = field(default_factory=dict)

    @property
    def where(self) -> str:
        """The key path of this table, e.g. `robots[1]`."""
        return self.prefix or "(top level)"

    def key(self, name: str) -> str:
        """`file: path.name` for an error about key `name` (or the label of its value's source)."""
        if name in self.labels:
            return self.labels[name]
        return f"{self.file}: {self.prefix + '.' if self.prefix else ''}{name}"

    def only(self, *allowed: str) -> None:
        """Reject keys that are not in `allowed`."""
        for name in self.data:
            if name not in allowed:
                fail(self.key(name), f"unknown key (allowed: {', '.join(allowed)})")

    def overlay(self, values: Mapping[str, tuple[str, object]]) -> Section:
        """This table with `values` ({key: (label, value)}) in place of the file's."""
        if not values:
            return self
        data = {**self.data, **{k: v for k, (_, v) in values.items()}}
        labels = {**self.labels, **{k: label for k, (label, _) in values.items()}}
        return Section(data, self.file, self.prefix, self.base_dir, labels)

    def _get(self, name: str, default: object) -> Any:
        """Return the raw value of `name`, or `default`; fails if it is required and absent."""
        if name in self.data:
            return self.data[name]
        return self._default(name, default)

    def _default(self, name: str, default: D | Required) -> D:
        """`default` for the absent key `name`; fails if it is required."""
        if isinstance(default, _Required):
            fail(self.key(name), "is required")
        return default

    def section(self, name: str, required: bool = False) -> Section:
        """A sub-table (empty when absent and not required)."""
        value = self._get(name, REQUIRED if required else {})
        if not isinstance(value, dict):
            fail(self.key(name), f"must be a table, not {_type_name(value)}")
        return Section(
            value, self.file, f"{self.prefix + '.' if self.prefix else ''}{name}", self.base_dir
        )

    def table_list(self, name: str) -> list[Section]:
        """An array of tables such as `[[robots]]`."""
        value = self.data.get(name, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            fail(self.key(name), f"must be an array of tables ([[{name}]])")
        where = f"{self.prefix + '.' if self.prefix else ''}{name}"
        return [Section(v, self.file, f"{where}[{i}]", self.base_dir) for i, v in enumerate(value)]

    def string(
        self, name: str, default: D | Required = REQUIRED, min_len: int = 0, max_len: int = 4096
    ) -> str | D:
        """A string of min_len..max_len characters."""
        if name not in self.data:
            return self._default(name, default)
        value = self.data[name]
        if not isinstance(value, str):
            fail(self.key(name), f"must be a string, not {_type_name(value)}")
        if not min_len <= len(value) <= max_len:
            fail(self.key(name), f"must be {min_len}-{max_len} characters long")
        return value

    def boolean(self, name: str, default: bool | Required = REQUIRED) -> bool:
        """A true/false value."""
        value = self._get(name, default)
        if not isinstance(value, bool):
            fail(self.key(name), f"must be true or false, not {_type_name(value)}")
        return value

    def choice(
        self, name: str, options: tuple[str, ...], default: str | Required = REQUIRED
    ) -> str:
        """A string out of `options`."""
        value = self._get(name, default)
        if not isinstance(value, str):
            fail(self.key(name), f"must be a string, not {_type_name(value)}")
        if value not in options:
            shown = ", ".join(options) if len(options) <= 8 else ", ".join(options[:6]) + ", …"
            fail(self.key(name), f"{value!r} is not one of {shown}")
        return value

    def integer(
        self,
        name: str,
        default: D | Required = REQUIRED,
        low: int | None = None,
        high: int | None = None,
    ) -> int | D:
        """An integer in [low, high]."""
        if name not in self.data:
            return self._default(name, default)
        value = self.data[name]
        if isinstance(value, bool) or not isinstance(value, int):
            fail(self.key(name), f"must be an integer, not {_type_name(value)}")
        if (low is not None and value < low) or (high is not None and value > high):
            fail(self.key(name), f"{value} is outside {low}..{high}")
        return value

    def number(
        self, name: str, default: D | Required = REQUIRED, low: float | None = None
    ) -> float | D:
        """A finite float (integers accepted)."""
        if name not in self.data:
            return self._default(name, default)
        value = self.data[name]
        try:
            number = finite_number(value)
        except NotANumberError:
            fail(self.key(name), f"must be a number, not {_type_name(value)}")
        except NumberError:
            fail(self.key(name), f"{str(value)[:24]} is not a finite number")
        if low is not None and number < low:
            fail(self.key(name), f"{number:g} must be >= {low:g}")
        return number

    def positive(self, name: str, default: D | Required = REQUIRED) -> float | D:
        """A finite number > 0."""
        value = self.number(name, default)
        if isinstance(value, int | float) and value <= 0:
            fail(self.key(name), f"{value:g} must be positive")
        return value

    def numbers(
        self, name: str, count: int, default: D | Required = REQUIRED
    ) -> tuple[float, ...] | D:
        """An array of `count` finite numbers, as a tuple of floats."""
        if name not in self.data:
            return self._default(name, default)
        value = self.data[name]
        try:
            if not isinstance(value, list) or len(value) != count:
                raise NumberError(f"{count} numbers expected")
            return tuple(finite_number(v) for v in value)
        except NumberError:
            fail(self.key(name), f"must be an array of {count} finite numbers")

    def path(self, name: str, default: D) -> Path | D:
        """A file path, relative to the config file's folder."""
        if name not in self.data:
            return default
        value = self.string(name, min_len=1)
        p = Path(value).expanduser()
        return (p if p.is_absolute() else self.base_dir / p).resolve()

    def host_port(self, name: str, default: D) -> tuple[str, int] | D:
        """A `host:port` string."""
        if name not in self.data:
            return default
        value = self.string(name, min_len=3)
        host, sep, port = value.rpartition(":")
        if not sep or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
            fail(self.key(name), f"{value!r} is not host:port")
        return host, int(port)

    def rectangle(self, name: str) -> tuple[float, float, float, float] | None:
        """An optional `[x0, y0, x1, y1]` of finite numbers with x0 < x1 and y0 < y1."""
        box = self.numbers(name, 4, None)
        if box is None:
            return None
        x0, y0, x1, y1 = box
        if not (x0 < x1 and y0 < y1):
            fail(self.key(name), f"{list(box)} needs x0 < x1 and y0 < y1")
        return x0, y0, x1, y1

    def port_range(self, name: str, default: tuple[int, int]) -> tuple[int, int]:
        """A `[first, last]` pair of ports within 1024-65535."""
        value = self._get(name, list(default))
        if (
            not isinstance(value, list)
            or len(value) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in value)
        ):
            fail(self.key(name), "must be [first, last], two integer ports")
        first, last = value
        if not 1024 <= first <= last <= 65535:
            fail(self.key(name), f"{first}-{last} must be an ascending range within 1024-65535")
        return first, last
