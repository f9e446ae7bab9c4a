"""Imports flow one way: the import contracts in pyproject.toml, checked by import-linter."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import grimp

ROOT = Path(__file__).resolve().parent.parent
# In a child process: import-linter reconfigures logging, which would silence this process's loggers.
LINT = (
    "import sys; from importlinter.cli import lint_imports; sys.exit(lint_imports(no_cache=True))"
)


def test_import_contracts_are_kept() -> None:
    """Every contract holds; on failure the output names each import that breaks one."""
    result = subprocess.run(
        [sys.executable, "-c", LINT], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout, result.stdout


def test_no_module_imports_itself_back() -> None:
    """No import cycle between arena's modules, imports for the type checker included."""
    graph = grimp.build_graph("arena", cache_dir=None)
    cycles = {
        " -> ".join((module, *chain))
        for module in sorted(graph.modules)
        for imported in graph.find_modules_directly_imported_by(module)
        if (chain := graph.find_shortest_chain(importer=imported, imported=module))
    }
    assert not cycles, "import cycles:\n" + "\n".join(sorted(cycles))
