"""The server installed from a built wheel, outside the checkout, serves its pages and npm modules.

The wheel is built from this checkout (`pip wheel`, web/node_modules as `make setup` leaves it) and
installed without its dependencies into a fresh venv in a temp folder; that venv finds the
dependencies in the test's own environment through a path file (a plain path entry: the checkout's
editable install there is not processed), so nothing is downloaded.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import sysconfig
import tempfile
import urllib.request
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.serve_kit import REPO, Server

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]
JAVASCRIPT = {"text/javascript", "application/javascript"}  # either is a module script to browsers


@pytest.fixture(scope="module")
def root() -> Iterator[Path]:
    """A folder outside the checkout that the postgres user can traverse."""
    with tempfile.TemporaryDirectory(prefix="arena-wheel-") as folder:
        os.chmod(folder, 0o755)
        yield Path(folder)


@pytest.fixture(scope="module")
def wheel(root: Path) -> Path:
    """The wheel built from this checkout."""
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
         "--wheel-dir", str(root / "dist"), str(REPO)],
        check=True, timeout=300,
    )  # fmt: skip
    (built,) = (root / "dist").glob("arena_robots-*.whl")
    return built


def fetch(url: str) -> tuple[int, str, bytes]:
    """GET `url`: status, content type and body."""
    with urllib.request.urlopen(url, timeout=10) as response:
        return response.status, response.headers.get_content_type(), response.read()


def test_the_wheel_carries_the_pages_and_only_the_npm_files_they_import(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    for page in REPO.glob("web/*/index.html"):
        assert f"arena/web/{page.parent.name}/index.html" in names
    assert {
        "arena/web/home/home.js",
        "arena/web/shared/phone.css",
        "arena/web/play/page.js",
        "arena/web/node_modules/three/build/three.module.js",
        "arena/web/node_modules/three/build/three.core.js",
        "arena/web/node_modules/three/LICENSE",
        "arena/web/node_modules/socket.io-client/dist/socket.io.esm.min.js",
        "arena/http/static.py",
        "arena_calibration/boards.py",
        "arena_robot_clients/ev3/client.py",
        "arena_robot_clients/sim/robot.py",
        *(f"arena/sql/{path.name}" for path in (REPO / "sql").glob("*.sql")),
    } <= names
    assert any(n.startswith("arena/web/node_modules/three/examples/jsm/") for n in names)
    # Only names of this project at the top: no generic `calibration` or `robot_clients` package.
    packages = {n.split("/")[0] for n in names if n.endswith(".py")}
    assert packages == {"arena", "arena_calibration", "arena_robot_clients"}, packages
    unwanted = ("node_modules/three/src/", "node_modules/ws/", "arena/web/test/", ".map", "tests/")
    unwanted += ("node_modules/eslint", "node_modules/typescript", "eslint.config.js")
    assert not [n for n in names if any(u in n for u in unwanted)]


def test_the_installed_server_serves_pages_and_modules_outside_the_checkout(
    root: Path, wheel: Path
) -> None:
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-deps",
         str(wheel)],
        check=True, timeout=300,
    )  # fmt: skip
    site = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
        capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip
    (Path(site) / "arena_test_dependencies.pth").write_text(sysconfig.get_path("purelib") + "\n")
    where = root / "site"
    where.mkdir()
    located = subprocess.run(
        [str(python), "-c", "import arena.http.static as s, arena.store.migrations as m; "
         "print(s.__file__, s.WEB_DIR, m.SQL_DIR)"],
        capture_output=True, text=True, check=True, cwd=where,
    ).stdout.split()  # fmt: skip
    assert all(Path(p).is_relative_to(venv) for p in located), located  # not the checkout's

    (where / "arena.toml").write_text("")
    server = Server(where / "arena.toml", where / "data", command=[str(venv / "bin" / "arena")],
                    cwd=where)  # fmt: skip
    assert server.start()["status"] == "ok"
    try:
        for path in ("/", "/register", "/highscores", "/operator"):
            assert fetch(f"{server.url}{path}")[:2] == (200, "text/html"), path
        status, kind, page = fetch(f"{server.url}/play")
        assert (status, kind) == (200, "text/html")
        imports = json.loads(re.search(rb'<script type="importmap">(.*?)</script>', page, re.S)[1])[
            "imports"
        ]
        for name in ("three", "socket.io-client"):
            status, kind, body = fetch(server.url + imports[name])
            assert status == 200 and kind in JAVASCRIPT and len(body) > 10_000, name
        for path in ("/vendor/three/build/three.core.js", "/static/home/home.js"):
            status, kind, _ = fetch(server.url + path)
            assert status == 200 and kind in JAVASCRIPT, path
        addon = imports["three/addons/"] + "controls/OrbitControls.js"
        status, kind, _ = fetch(server.url + addon)
        assert status == 200 and kind in JAVASCRIPT, addon
    finally:
        code, log = server.stop()
    assert code == 0, log
    assert "missing" not in log, log  # no warning about absent npm files
