"""arena.toml for tests, written from tables: the one way a test makes a config file's text.

Tables are plain dicts (`{"gateway": {"host": "127.0.0.1", ...}, "robots": [{...}]}`); `merged`
lays one set over another (tables merged key by key, any other value replaced), so a kit's
defaults and a test's own keys meet without one of them being written twice, which TOML refuses.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomli_w

from arena.sim.ports import free_port_block


def merged(*layers: Mapping[str, Any] | None) -> dict[str, Any]:
    """The tables of every layer, later ones over earlier ones."""
    out: dict[str, Any] = {}
    for layer in layers:
        for key, value in (layer or {}).items():
            if isinstance(value, Mapping) and isinstance(out.get(key), dict):
                out[key] = merged(out[key], value)
            elif isinstance(value, Mapping):
                out[key] = merged(value)
            else:
                out[key] = value
    return out


def toml_text(*layers: Mapping[str, Any] | None) -> str:
    """arena.toml's text for the merged `layers`."""
    return tomli_w.dumps(merged(*layers))


def tables_of(text: str) -> dict[str, Any]:
    """The tables of a config text that a product builder wrote (to merge more onto it)."""
    return tomllib.loads(text)


def write_config(path: Path, *layers: Mapping[str, Any] | None) -> Path:
    """Write the merged `layers` to `path` (arena.toml); returns `path`."""
    path.write_text(toml_text(*layers), encoding="utf-8")
    return path


def loopback_gateway(ports: int, **keys: Any) -> dict[str, Any]:
    """A `[gateway]` on `ports` free loopback ports: the main port, then the pool of the rest."""
    base = free_port_block(ports)
    return {
        "host": "127.0.0.1",
        "main_port": base,
        "pool_ports": [base + 1, base + ports - 1],
        **keys,
    }
