"""Build hook: a built wheel carries the browser pages, the npm files they import and the schema
migrations.

Everything else is declared in pyproject.toml. `pip wheel .` (or `python -m build --wheel`) copies
web/'s pages and, from web/node_modules (`npm ci --prefix web`), the files the pages' import map
points at into `arena/web/` inside the wheel, and sql/'s migrations into `arena/sql/`;
`arena.http.static` and `arena.store.migrations` read them from there when the package is
installed. An editable install (`pip install -e .`) reads web/ and sql/ from the checkout.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py
from setuptools.errors import SetupError

ROOT = Path(__file__).resolve().parent
WEB = ROOT / "web"
SQL = ROOT / "sql"
PAGES = ("*.html", "*.js", "*.css")
# npm's folder (copied selectively below), the node tests and the lint config
NOT_PAGES = ("node_modules", "test", "eslint.config.js")
# npm package -> the files of it that the pages import (the import map's /vendor/ URLs).
VENDORED = {
    "three": ("LICENSE", "package.json", "build/*.js", "examples/jsm/**/*"),
    "socket.io-client": ("LICENSE", "package.json", "dist/*.js"),
}


def web_files() -> list[Path]:
    """Paths under web/ that go into the wheel."""
    pages = [
        path
        for pattern in PAGES
        for path in WEB.rglob(pattern)
        if path.relative_to(WEB).parts[0] not in NOT_PAGES
    ]
    vendored = []
    for package, patterns in VENDORED.items():
        root = WEB / "node_modules" / package
        if not root.is_dir():
            raise SetupError(f"{root} is missing: run `npm ci --prefix web` before building")
        vendored += [path for pattern in patterns for path in root.glob(pattern)]
    return sorted(path for path in {*pages, *vendored} if path.is_file())


class BuildWithWeb(build_py):
    """build_py that also copies the web files into arena/web/ and the migrations into arena/sql/."""

    def run(self) -> None:
        """Build the Python packages, then add the web files and migrations (not when editable)."""
        if not self.editable_mode:
            # build/lib outlives a build: a module moved or renamed since would ship twice.
            shutil.rmtree(self.build_lib, ignore_errors=True)
        super().run()
        if self.editable_mode:
            return
        target = Path(self.build_lib) / "arena" / "web"
        for path in web_files():
            destination = target / path.relative_to(WEB)
            destination.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, destination)
        migrations = Path(self.build_lib) / "arena" / "sql"
        migrations.mkdir(parents=True)
        for path in sorted(SQL.glob("*.sql")):
            shutil.copy2(path, migrations / path.name)


# Top-level folders installed under names no other project would pick (the folders keep theirs).
RENAMED = {"arena_calibration": "calibration", "arena_robot_clients": "robot_clients"}


def packages() -> list[str]:
    """Arena and its sub-packages, and each renamed folder's packages under its installed name."""
    found = find_packages(include=["arena", "arena.*"])
    for name, folder in RENAMED.items():
        found += [name, *(f"{name}.{sub}" for sub in find_packages(folder))]
    return found


setup(cmdclass={"build_py": BuildWithWeb}, packages=packages(), package_dir=RENAMED)
