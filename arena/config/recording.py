"""The [recording] section: where MCAP recordings go and the limits that keep a disk from filling."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from arena.config.tables import Section, fail


@dataclass(frozen=True)
class RecordingConfig:
    """`[recording]`: the folder, the rotation of files and the limits of what is kept."""

    # Relative to the data dir (recordings are the arena's data, like its database).
    dir: Path
    max_file_mb: float = 256.0
    max_file_minutes: float = 30.0
    max_total_mb: float = 2048.0
    max_age_days: float = 14.0
    snapshot_hz: float = 5.0

    def directory(self, data_dir: Path) -> Path:
        """The folder itself: `dir` as given when absolute, else inside `data_dir`."""
        return self.dir if self.dir.is_absolute() else data_dir / self.dir


def _bounded(sec: Section, name: str, default: float, low: float, high: float) -> float:
    value = sec.positive(name, default)
    if not low <= value <= high:
        fail(sec.key(name), f"{value:g} is outside {low:g}..{high:g}")
    return value


def parse_recording(sec: Section) -> RecordingConfig | None:
    """None when the section has no `dir`: nothing is recorded."""
    sec.only(
        "dir", "max_file_mb", "max_file_minutes", "max_total_mb", "max_age_days", "snapshot_hz"
    )
    directory = sec.string("dir", None, min_len=1, max_len=1024)
    if directory is None:
        if sec.data:
            fail(sec.key("dir"), "is required to record (the folder for the MCAP files)")
        return None
    max_file_mb = _bounded(sec, "max_file_mb", 256.0, 1.0, 65536.0)
    max_total_mb = _bounded(sec, "max_total_mb", 2048.0, 1.0, 2**22)
    if max_total_mb < max_file_mb:
        fail(sec.key("max_total_mb"), f"{max_total_mb:g} is less than max_file_mb {max_file_mb:g}")
    return RecordingConfig(
        dir=Path(directory).expanduser(),
        max_file_mb=max_file_mb,
        max_file_minutes=_bounded(sec, "max_file_minutes", 30.0, 0.1, 1440.0),
        max_total_mb=max_total_mb,
        max_age_days=_bounded(sec, "max_age_days", 14.0, 0.001, 3650.0),
        snapshot_hz=_bounded(sec, "snapshot_hz", 5.0, 0.1, 60.0),
    )
