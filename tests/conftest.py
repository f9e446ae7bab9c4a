"""Shared fixtures: the real-image test data folder."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def test_data() -> Path:
    """The real photo folder (`$ARENA_TEST_DATA`, default ../shared/data); skip when absent.

    Under CI (`CI=true`) a missing folder is a failure, not a skip.
    """
    folder = Path(os.environ.get("ARENA_TEST_DATA", REPO.parent / "shared" / "data"))
    if not (folder / "README.md").is_file():
        reason = f"real-image test data not found at {folder} (set ARENA_TEST_DATA)"
        if os.environ.get("CI") == "true":
            pytest.fail(reason)
        pytest.skip(reason)
    return folder


pytest_plugins = ["tests.browser", "tests.pages_kit", "tests.pg"]  # pg: PostgreSQL cluster fixtures
