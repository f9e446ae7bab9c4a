# The checks of `make lint`, before each commit: `make setup && .venv/bin/pre-commit install`.
# Local hooks run the tools installed in .venv (the versions pyproject.toml and the lock pin), so
# pre-commit downloads no hook repositories of its own.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/ruff format --check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy ([tool.mypy] in pyproject.toml)
        entry: .venv/bin/mypy
        language: system
        pass_filenames: false
        types_or: [python, pyi]
      - id: import-contracts
        name: import contracts (lint-imports, [tool.importlinter] in pyproject.toml)
        entry: .venv/bin/lint-imports
        language: system
        pass_filenames: false
        types: [python]
