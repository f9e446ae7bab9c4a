"""The browser client's pure page logic (web/test/*.test.js) under Node's built-in test runner."""

from __future__ import annotations

import re
import shutil
import subprocess

import pytest

from tests.conftest import REPO


def test_node_unit_tests_pass() -> None:
    node = shutil.which("node")
    if node is None:
        pytest.fail("node not found: install Node 20+ (see README, `make test`)")
    result = subprocess.run(
        [node, "--test", "--test-reporter=tap", "web/test/"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stdout[-6000:] + result.stderr[-2000:]
    # Guard against a vacuous pass: the runner found and ran the tests.
    passed = re.search(r"^# pass (\d+)$", result.stdout, re.MULTILINE)
    assert passed is not None and int(passed.group(1)) >= 10, result.stdout[-2000:]
