"""Files only their owner may read: configs with passwords, private keys."""

from __future__ import annotations

import os
from pathlib import Path


def write_private(path: Path, data: str | bytes) -> None:
    """Write `data` (text as UTF-8) to `path` with mode 600 from its creation on, replacing the
    file whole."""
    temp = path.with_name(f".{path.name}.tmp")
    temp.unlink(missing_ok=True)  # a leftover could have a looser mode
    fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as handle:
        handle.write(data.encode("utf-8") if isinstance(data, str) else data)
    os.replace(temp, path)
