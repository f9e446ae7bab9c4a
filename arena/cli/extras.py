"""The tools' own dependencies (the `tools` extra): without them a tool says what to install."""

from __future__ import annotations

import importlib

# Import name -> PyPI name of each package in pyproject.toml's `tools` extra.
TOOLS = {"matplotlib": "matplotlib", "fpdf": "fpdf2", "tqdm": "tqdm", "PIL": "pillow"}
INSTALL = (
    "pip install 'arena-robots[tools]' (in a checkout: make setup, or pip install -e '.[tools]')"
)


class MissingExtra(Exception):
    """A tool needs packages of an extra that is not installed; the message says what to run."""


def require_tools(tool: str, *modules: str) -> None:
    """Raise `MissingExtra` naming `tool` unless every one of `modules` imports."""
    missing = []
    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError:
            missing.append(TOOLS[module])
    if missing:
        raise MissingExtra(f"{tool} needs {', '.join(missing)} (the tools extra): {INSTALL}")
