"""Imports flow one way (DESIGN.md): a package imports only lower layers; peers meet on the bus."""

from __future__ import annotations

import ast
from pathlib import Path

ARENA = Path(__file__).resolve().parent.parent / "arena"

# model <- config <- vision, robots, store, tracking <- bus <- game, missions, hub, http <- app <- cli.
# `keys` names the app's shared services, so it sits just above the bus; `sim` drives the lower
# layers for demos and tests; `services` wires the I/O layers to the bus for app.py.
LAYER = {
    "model": 0, "config": 0.5,
    "vision": 1, "robots": 1, "store": 1, "tracking": 1,
    "bus": 2, "keys": 2.5,
    "game": 3, "missions": 3, "hub": 3, "http": 3, "sim": 3,
    "services": 4, "app": 5, "cli": 6, "__main__": 7,
}  # fmt: skip


def arena_imports(path: Path) -> list[tuple[int, str]]:
    """(line, top-level arena package) for every `arena.*` import in a file."""
    found = []
    tree = ast.parse(path.read_text(encoding="utf-8"))
    type_only = {  # imports under `if TYPE_CHECKING:` are for the type checker, not run
        id(inner)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING"
        for inner in ast.walk(node)
    }
    for node in ast.walk(tree):
        if id(node) in type_only:
            continue
        names = []
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        found += [(node.lineno, n.split(".")[1]) for n in names if n.startswith("arena.")]
    return found


def test_every_arena_package_has_a_layer() -> None:
    packages = {p.stem if p.is_file() else p.name for p in ARENA.iterdir()}
    packages -= {"__init__", "__pycache__"}
    assert packages <= set(LAYER), f"give these a layer: {sorted(packages - set(LAYER))}"


def test_imports_only_go_down() -> None:
    wrong = []
    for path in sorted(ARENA.rglob("*.py")):
        own = path.relative_to(ARENA).parts[0].removesuffix(".py")
        if own == "__init__":
            continue
        for line, other in arena_imports(path):
            same = other == own
            if not same and LAYER[other] >= LAYER[own]:
                wrong.append(f"{path.relative_to(ARENA.parent)}:{line}: {own} imports {other}")
    assert wrong == []
