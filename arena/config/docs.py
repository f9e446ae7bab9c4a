"""The configuration reference, made from the schema: `python -m arena.config.docs [--check]`.

It rewrites the part of docs/configuration.md between the two marker lines below (the prose
around it is written by hand); `--check` exits 1 when the committed page differs from the schema.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from arena.config.schema import REQUIRED, Key, Kind, TableList, env_name, keys_of
from arena.config.types import TOP_LEVEL

BEGIN = "<!-- BEGIN the reference, made by `make docs` from arena/config/types.py -->"
END = "<!-- END the reference -->"
PAGE = Path(__file__).resolve().parents[2] / "docs" / "configuration.md"


def reference(top_level: dict[str, Kind[Any]] = TOP_LEVEL) -> str:
    """Every key of arena.toml: one table of keys per TOML table, in the schema's order."""
    parts: list[str] = []
    for name, kind in top_level.items():
        cls = kind.subtable()
        assert cls is not None
        array = isinstance(kind, TableList)
        parts.extend(_section(name, cls, array, env=not array))
    return "\n".join(parts).rstrip() + "\n"


def _section(path: str, cls: type, array: bool, env: bool, doc: str = "") -> list[str]:
    """The heading, the description and the key table of the table `cls` at `path`, then the
    sections of its arrays of tables."""
    heading = f"[[{path}]]" if array else f"[{path}]"
    about = (cls.__doc__ or "").strip() + (f" {doc[:1].upper()}{doc[1:]}." if doc else "")
    lines = [f"### `{heading}`", "", about, ""]
    lines += ["| key | type | default | environment | meaning |", "|---|---|---|---|---|"]
    later: list[str] = []
    for key in keys_of(cls):
        sub = key.kind.subtable()
        if isinstance(key.kind, TableList) and sub is not None:
            later += _section(f"{path}.{key.name}", sub, array=True, env=False, doc=key.doc)
            continue
        lines.append(_row(key.name, key, _env(f"{path}.{key.name}", key, env)))
        if sub is not None:
            for inner in keys_of(sub):
                lines.append(_row(f"{key.name}.{inner.name}", inner, ""))
    return [*lines, "", *later]


def _env(dotted: str, key: Key, env: bool) -> str:
    """The key's environment variable, when it has one."""
    return f"`{env_name(dotted, key)}`" if env and key.kind.scalar else ""


def _row(name: str, key: Key, env: str) -> str:
    """One key's line of the table."""
    kind = key.kind
    bounds = kind.bounds()
    type_text = f"{kind.type_name}, {bounds}" if bounds else kind.type_name
    if key.default_doc:
        default = key.default_doc
    elif key.default is REQUIRED:
        default = "required"
    elif key.default is None or key.secret:
        default = "none"
    elif kind.subtable() is not None:
        default = "its keys' defaults"
    else:
        default = f"`{kind.show(key.default)}`"
    meaning = key.doc + (" (a secret: never logged nor shown on a page)" if key.secret else "")
    cells = (f"`{name}`", type_text, default, env, meaning)
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def page_with_reference(page: str) -> str:
    """`page` with the text between BEGIN and END replaced by the current reference."""
    start, end = page.find(BEGIN), page.find(END)
    if start < 0 or end < start:
        raise ValueError(f"the page has no {BEGIN!r} ... {END!r} block")
    return page[: start + len(BEGIN)] + "\n\n" + reference() + "\n" + page[end:]


def main(argv: list[str] | None = None) -> int:
    """Rewrite the reference in docs/configuration.md, or with --check say whether it is current."""
    parser = argparse.ArgumentParser(prog="python -m arena.config.docs", description=__doc__)
    parser.add_argument("--check", action="store_true", help="exit 1 if the page is out of date")
    parser.add_argument("--page", type=Path, default=PAGE, help="the page (docs/configuration.md)")
    args = parser.parse_args(argv)
    page = args.page.read_text(encoding="utf-8")
    current = page_with_reference(page)
    if args.check:
        if current != page:
            print(f"{args.page} is out of date: run `make docs`", file=sys.stderr)
            return 1
        return 0
    if current != page:
        args.page.write_text(current, encoding="utf-8")
        print(f"wrote {args.page}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
