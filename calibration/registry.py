"""The camera registry: a TOML file mapping camera ids to sources (replaces device_info.txt)."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

from .io import atomic_write_bytes

CAMERA_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


class RegistryError(ValueError):
    """A registry file or camera id that cannot be used, naming the file and key."""


def check_camera_id(camera_id: str) -> str:
    """A camera id that is safe as a folder name; raise RegistryError otherwise."""
    if not CAMERA_ID.match(camera_id):
        raise RegistryError(
            f"camera id {camera_id!r}: use letters, digits, '_', '-' or '.', starting with a "
            "letter or digit (it names a folder)"
        )
    return camera_id


def load_registry(path: Path) -> dict[str, str]:
    """Camera id -> source from `path`; an absent file is an empty registry."""
    if not path.exists():
        return {}
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise RegistryError(f"{path}: cannot read the camera registry: {err}") from None
    unknown = set(data) - {"cameras"}
    if unknown:
        raise RegistryError(f"{path}: {sorted(unknown)[0]}: unknown key (only [cameras.<id>])")
    cameras = data.get("cameras", {})
    if not isinstance(cameras, dict):
        raise RegistryError(f"{path}: cameras: must be a table")
    registry: dict[str, str] = {}
    for camera_id, entry in cameras.items():
        where = f"{path}: cameras.{camera_id}"
        if not CAMERA_ID.match(camera_id):
            raise RegistryError(f"{where}: not a valid camera id")
        if not isinstance(entry, dict) or set(entry) - {"source"}:
            raise RegistryError(f"{where}: must be a table with only a 'source' key")
        source = entry.get("source")
        if not isinstance(source, str) or not source.strip():
            raise RegistryError(f"{where}.source: must be a non-empty string")
        registry[camera_id] = source
    return registry


def save_registry(path: Path, registry: dict[str, str]) -> None:
    """Write the registry as TOML through a temporary name."""
    lines = ["# arena camera registry: camera id -> source (IP Webcam URL or device index)", ""]
    for camera_id in sorted(registry):
        check_camera_id(camera_id)
        # A JSON string with ASCII escapes is a valid TOML basic string.
        lines += [f"[cameras.{camera_id}]", f"source = {json.dumps(registry[camera_id])}", ""]
    atomic_write_bytes(path, "\n".join(lines).encode("utf-8"))
