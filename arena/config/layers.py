"""Where a setting's value comes from: a command-line flag, then an `ARENA_*` environment
variable, then the config file, then the default.

The variable of each key is derived from the schema (`server.port` -> `ARENA_SERVER_PORT`;
`server.data_dir` is `ARENA_DATA_DIR`), and its text is read with the key's own kind and bounds,
so an error names the variable (`ARENA_SERVER_PORT: 70000 is outside 1..65535`). A relative path
from a flag or a variable counts from the working directory, as a shell user expects; one in the
file counts from the file's folder. An empty variable counts as unset.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from arena.config.load import load_config
from arena.config.schema import Context, FilePath, Key, env_keys, text_value
from arena.config.tables import ConfigError, Section
from arena.config.types import TOP_LEVEL, ArenaConfig

CONFIG_VARIABLE = "ARENA_CONFIG"
DEFAULT_CONFIG = Path("arena.toml")

Overrides = dict[str, tuple[str, object]]  # a mutable arena.config.load.Overrides

_KEYS: dict[str, tuple[str, Key]] = {dotted: (var, key) for dotted, var, key in env_keys(TOP_LEVEL)}


def variables() -> dict[str, str]:
    """{dotted key: its environment variable} for every key that has one."""
    return {dotted: var for dotted, (var, _) in _KEYS.items()}


def config_path(flag: str | None, environ: Mapping[str, str]) -> Path:
    """The config file: `--config`, else ARENA_CONFIG, else arena.toml here."""
    return Path(flag or environ.get(CONFIG_VARIABLE) or DEFAULT_CONFIG)


def load_layered(
    config_flag: str | None,
    flags: Mapping[str, tuple[str, str | None]],
    environ: Mapping[str, str],
) -> ArenaConfig:
    """The config of a command: its file (`--config`, ARENA_CONFIG or ./arena.toml) with the
    flags, then the ARENA_* variables, winning over it."""
    path = config_path(config_flag, environ)
    if not path.exists():
        if config_flag:
            how = ""
        elif environ.get(CONFIG_VARIABLE):
            how = f" (from {CONFIG_VARIABLE})"
        else:
            how = f" (give --config FILE or set {CONFIG_VARIABLE})"
        raise ConfigError(f"{path}: file not found{how}")
    return load_config(path, layered(flags, environ))


def from_environment(environ: Mapping[str, str]) -> Overrides:
    """The values the `ARENA_*` variables set, labelled with the variable's name."""
    found: Overrides = {}
    for dotted, (var, key) in _KEYS.items():
        text = environ.get(var)
        if text:
            found[dotted] = (var, _value(key, text, var))
    return found


def from_flags(flags: Mapping[str, tuple[str, str | None]]) -> Overrides:
    """The values given on the command line: {dotted key: (flag, text or None when absent)}."""
    found: Overrides = {}
    for dotted, (flag, text) in flags.items():
        if text is not None:
            found[dotted] = (flag, _value(_KEYS[dotted][1], text, flag))
    return found


def layered(flags: Mapping[str, tuple[str, str | None]], environ: Mapping[str, str]) -> Overrides:
    """What wins over the config file: the flags, then the environment."""
    return {**from_environment(environ), **from_flags(flags)}


def without_file(dotted: str, flag: tuple[str, str | None], environ: Mapping[str, str]) -> object:
    """One key's value by the same rule for a command that reads no config file (`arena demo`):
    the flag, else the variable, else the default."""
    key = _KEYS[dotted][1]
    table, _, name = dotted.partition(".")
    values = layered({dotted: flag}, environ)
    sec = Section({}, "(default)", table, Path.cwd()).overlay(
        {name: values[dotted]} if dotted in values else {}
    )
    return key.kind.read(sec, name, key.default, Context())


def _value(key: Key, text: str, where: str) -> object:
    """A flag's or a variable's text as the value the key's kind reads."""
    if isinstance(key.kind, FilePath) and key.kind.of_file:
        return str(Path(text).expanduser().resolve())
    return text_value(key, text, where)
