"""Style rule: every module, class and function in the packages has a docstring."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("arena", "calibration", "robot_clients")
DEFINITIONS = (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)


def missing_docstrings(path: Path) -> list[str]:
    """List `path:line name` for the module and each definition in it that has no docstring."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    where = path.relative_to(ROOT).as_posix()
    missing = [] if ast.get_docstring(tree) else [f"{where}:1 (module)"]
    for node in ast.walk(tree):
        if isinstance(node, DEFINITIONS) and not ast.get_docstring(node):
            missing.append(f"{where}:{node.lineno} {node.name}")
    return missing


def test_packages_are_found() -> None:
    """Guard against a vacuous pass: each package folder exists and holds Python files."""
    for package in PACKAGES:
        assert any((ROOT / package).rglob("*.py")), f"no Python files under {package}/"


def test_every_module_class_and_function_has_a_docstring() -> None:
    """Fail naming each module, class and function (nested and private too) without a docstring."""
    missing = [
        entry
        for package in PACKAGES
        for path in sorted((ROOT / package).rglob("*.py"))
        for entry in missing_docstrings(path)
    ]
    assert not missing, "missing docstrings:\n" + "\n".join(missing)
