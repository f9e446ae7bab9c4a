"""`tsc --checkJs` holds a page to the wire types: a field the server does not send fails it."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

WEB = Path(__file__).resolve().parent.parent / "web"
TSC = WEB / "node_modules" / ".bin" / "tsc"

PAGE = """\
/** @param {import(%s).GameSnapshot} snapshot */
export function countdownText(snapshot) {
  return `starts in ${snapshot.%s} s`;
}
"""


def check(folder: Path, field: str) -> subprocess.CompletedProcess[str]:
    """Type-check a page module reading `snapshot.<field>` with web/'s own settings."""
    wire = json.dumps(str(WEB / "shared" / "wire.js"))
    (folder / "page.js").write_text(PAGE % (wire, field), encoding="utf-8")
    config = {"extends": str(WEB / "tsconfig.json"), "include": ["page.js"], "exclude": []}
    (folder / "tsconfig.json").write_text(json.dumps(config), encoding="utf-8")
    if not TSC.exists():
        pytest.skip("web/node_modules is missing: make web-deps")
    return subprocess.run(
        [str(TSC), "-p", str(folder / "tsconfig.json")],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip


def test_a_field_the_server_sends_passes_and_a_misspelt_one_fails(tmp_path: Path) -> None:
    assert check(tmp_path, "countdown_s").returncode == 0
    wrong = check(tmp_path, "countdown")
    assert wrong.returncode != 0
    assert "Property 'countdown' does not exist on type 'GameSnapshot'" in wrong.stdout
