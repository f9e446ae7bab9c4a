"""Shared fixtures: the real-image test data folder."""

from __future__ import annotations

import os
import sys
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


def pytest_collection_finish(session: pytest.Session) -> None:
    """Compile the game's and the edge fit's numba kernels once, before the first test, when tests
    using them were collected.

    A fresh clone has no numba cache yet: compiling takes ~6 s of CPU, far longer on a busy
    machine, and inside the first game test it would count against that test's timeout. After
    this the kernels load from the cache beside arena/game/ (`arena serve` subprocesses too).
    """
    if session.items and "arena.game" in sys.modules:
        from arena.game import Bounds, GameSettings, World, warm_up

        warm_up(World.of(GameSettings(bounds=Bounds(0.0, 0.0, 3.0, 2.0))))
    if session.items and "arena.vision.edges" in sys.modules:  # the marker edge fits too
        from arena.vision import edges

        edges.warm_up()


pytest_plugins = [
    "tests.browser",
    "tests.pages_kit",
    "tests.pg",
    "tests.redis_kit",
]  # pg: PostgreSQL cluster fixtures
