"""The configuration reference is made from the schema, and every declared default is valid."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from arena.config.docs import PAGE, page_with_reference, reference
from arena.config.schema import REQUIRED, Context, Key, keys_of, read_table
from arena.config.tables import Section
from arena.config.types import TOP_LEVEL

REPO = Path(__file__).resolve().parent.parent


def _all_keys() -> list[tuple[str, type, Key]]:
    """(dotted path, table class, key) of every declared key, nested tables included."""
    found: list[tuple[str, type, Key]] = []
    tables = [(name, kind.subtable()) for name, kind in TOP_LEVEL.items()]
    while tables:
        path, cls = tables.pop()
        assert cls is not None
        for key in keys_of(cls):
            found.append((f"{path}.{key.name}", cls, key))
            sub = key.kind.subtable()
            if sub is not None:
                tables.append((f"{path}.{key.name}", sub))
    return found


def test_the_committed_page_is_the_generated_one() -> None:
    page = PAGE.read_text(encoding="utf-8")
    assert page_with_reference(page) == page, "docs/configuration.md is stale: run `make docs`"


def test_the_check_fails_on_a_stale_page_and_passes_on_a_current_one(tmp_path: Path) -> None:
    stale = tmp_path / "configuration.md"
    stale.write_text(
        PAGE.read_text(encoding="utf-8").replace("| `ARENA_SERVER_PORT` |", "| `PORT` |")
    )
    command = [sys.executable, "-m", "arena.config.docs", "--page", str(stale)]
    failed = subprocess.run([*command, "--check"], capture_output=True, text=True, check=False)
    assert failed.returncode == 1 and "run `make docs`" in failed.stderr
    assert subprocess.run(command, check=True, capture_output=True).returncode == 0
    assert stale.read_text(encoding="utf-8") == PAGE.read_text(encoding="utf-8")
    assert subprocess.run([*command, "--check"], check=False).returncode == 0


def test_every_key_is_documented_with_its_path_and_a_doc_string() -> None:
    text = reference()
    for dotted, _, key in _all_keys():
        assert key.doc.strip(), f"{dotted} has no doc string"
        shown = (f"| `{key.name}` |", f".{key.name}` |", f"### `[[{dotted}]]`")
        assert any(s in text for s in shown), dotted


@pytest.mark.parametrize(
    ("dotted", "cls", "key"),
    [k for k in _all_keys() if k[2].default not in (REQUIRED, None) and not k[2].kind.subtable()],
    ids=lambda v: v if isinstance(v, str) else "",
)
def test_each_default_as_the_reference_writes_it_reads_back_as_the_default(
    dotted: str, cls: type, key: Key, tmp_path: Path
) -> None:
    """What the reference shows is valid TOML that the key's own kind reads as its default."""
    value = tomllib.loads(f"v = {key.kind.show(key.default)}")["v"]
    sec = Section({key.name: value}, "arena.toml", dotted.rpartition(".")[0], tmp_path)
    read = key.kind.read(sec, key.name, key.default, Context())
    if isinstance(key.default, Path):
        assert read == (tmp_path / key.default).resolve()
    else:
        assert read == key.default


def test_an_empty_table_is_its_declared_defaults(tmp_path: Path) -> None:
    for name, kind in TOP_LEVEL.items():
        cls = kind.subtable()
        assert cls is not None
        if all(k.default is not REQUIRED for k in keys_of(cls)):
            value = read_table(cls, Section({}, "arena.toml", name, tmp_path), Context())
            assert value == cls(**{k.name: k.default for k in keys_of(cls)}), name
