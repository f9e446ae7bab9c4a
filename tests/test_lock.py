"""requirements.lock is up to date with pyproject.toml: every requirement pinned exactly, hashed.

Read offline (no index is asked): `make lock` rewrites the lock, `make lock-check` re-resolves it
against the package index and fails on any difference.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

REPO = Path(__file__).resolve().parent.parent
PIN = re.compile(r"^(?P<name>[A-Za-z0-9][A-Za-z0-9._-]*)==(?P<version>[^\s;\\]+)")
PROJECT = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]
# What uv writes under a pin the project itself asks for.
FROM_PYPROJECT = f"{PROJECT['name']} (pyproject.toml)"


def pyproject_requirements() -> list[Requirement]:
    """The server's requirements and those of every extra."""
    texts = [*PROJECT["dependencies"]]
    for extra in PROJECT["optional-dependencies"].values():
        texts += extra
    return [Requirement(text) for text in texts]


def lock_entries() -> list[tuple[str, Version, list[str], list[str]]]:
    """(name, version, hashes, what needs it) for each pin of requirements.lock."""
    entries: list[tuple[str, Version, list[str], list[str]]] = []
    for line in (REPO / "requirements.lock").read_text(encoding="utf-8").splitlines():
        pin = PIN.match(line)
        if pin:
            entries.append((canonicalize_name(pin["name"]), Version(pin["version"]), [], []))
        elif entries and (hashed := re.search(r"--hash=(sha256:[0-9a-f]{64})", line)):
            entries[-1][2].append(hashed[1])
        elif entries and (via := re.match(r"\s*#\s+(?:via\s+)?(\S.*)$", line)):
            if via[1] != "via":
                entries[-1][3].append(via[1].strip())
        elif line.strip() and not line.lstrip().startswith("#"):
            raise AssertionError(f"requirements.lock: not an exact pin: {line!r}")
    return entries


def test_every_requirement_is_pinned_to_a_version_it_allows() -> None:
    entries = lock_entries()
    pinned: dict[str, list[Version]] = {}
    for name, version, _, _ in entries:
        pinned.setdefault(name, []).append(version)
    for requirement in pyproject_requirements():
        versions = pinned.get(canonicalize_name(requirement.name))
        assert versions, f"{requirement} is not in requirements.lock: run `make lock`"
        for version in versions:
            assert requirement.specifier.contains(version, prereleases=True), (
                f"requirements.lock pins {requirement.name}=={version}, outside {requirement}: "
                "run `make lock`"
            )


def test_the_lock_holds_nothing_pyproject_no_longer_asks_for() -> None:
    direct = {name for name, _, _, needed_by in lock_entries() if FROM_PYPROJECT in needed_by}
    wanted = {canonicalize_name(r.name) for r in pyproject_requirements()}
    assert direct == wanted, "requirements.lock is out of date: run `make lock`"


def test_every_pin_is_hashed_and_needed_by_something() -> None:
    entries = lock_entries()
    assert len(entries) > 30  # the whole tree, not only the direct requirements
    for name, version, hashes, needed_by in entries:
        assert hashes, f"{name}=={version} has no --hash"
        assert needed_by, f"{name}=={version} says nothing needs it"
