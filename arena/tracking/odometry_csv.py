"""Reading the `arena track` odometry CSV (`t,robot,omega_left,omega_right`), rejecting bad rows."""

from __future__ import annotations

import csv
import math
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from arena.config import ArenaConfig
from arena.model.types import OdometrySample

COLUMNS = ("t", "robot", "omega_left", "omega_right")
# Wheel speeds beyond this multiple of a robot's max_wheel_speed_rad_s are sensor garbage.
SPEED_MARGIN = 1.5
MAX_T = 1e7  # seconds; larger times are corrupt values, not a long recording


class OdometryFileError(ValueError):
    """The file cannot be used at all (missing, unreadable, wrong header)."""


@dataclass(frozen=True)
class OdometryLog:
    """The usable samples, sorted by time, and why the other rows were rejected."""

    samples: tuple[OdometrySample, ...]
    rejected: dict[str, int]

    def summary(self) -> str:
        """One line for stderr: rows used and rejections by reason."""
        if not self.rejected:
            return f"odometry: {len(self.samples)} rows used, none rejected"
        reasons = ", ".join(f"{n} {why}" for why, n in sorted(self.rejected.items()))
        return f"odometry: {len(self.samples)} rows used, rejected {reasons}"


def read_odometry(path: Path, config: ArenaConfig) -> OdometryLog:
    """Parse and validate an odometry CSV for the robots of `config`."""
    limits = {r.name: r.max_wheel_speed_rad_s * SPEED_MARGIN for r in config.robots}
    rejected: Counter[str] = Counter()
    samples: list[OdometrySample] = []
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            reader = csv.reader(fh)
            header = [c.strip() for c in next(reader, [])]
            if tuple(header) != COLUMNS:
                raise OdometryFileError(
                    f"{path}: header must be {','.join(COLUMNS)}, not {','.join(header) or 'empty'}"
                )
            for row in reader:
                if not any(cell.strip() for cell in row):
                    continue  # blank lines are layout, not data
                sample, why = _parse_row(row, limits)
                if sample is None:
                    rejected[why] += 1
                else:
                    samples.append(sample)
    except FileNotFoundError:
        raise OdometryFileError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise OdometryFileError(f"{path}: cannot read: {err}") from None
    samples.sort(key=lambda s: s.t)
    return OdometryLog(tuple(samples), dict(rejected))


def _parse_row(row: list[str], limits: dict[str, float]) -> tuple[OdometrySample | None, str]:
    """A sample, or None and the reason the row is rejected."""
    if len(row) != len(COLUMNS):
        return None, "malformed"
    robot = row[1].strip()
    try:
        t, left, right = float(row[0]), float(row[2]), float(row[3])
    except ValueError:
        return None, "malformed"
    if not all(math.isfinite(v) for v in (t, left, right)):
        return None, "NaN/inf"
    if t < 0:
        return None, "negative time"
    if t > MAX_T:
        return None, "huge time"
    if robot not in limits:
        return None, "unknown robot"
    if max(abs(left), abs(right)) > limits[robot]:
        return None, "implausible wheel speed"
    return OdometrySample(robot, t, left, right), ""
