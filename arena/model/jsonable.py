"""Value objects as plain JSON data, for every place that sends them to a browser."""

from __future__ import annotations

import dataclasses
import enum
import math
from datetime import datetime
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from arena.model.types import Pose2D


# Each dataclass's field names, looked up once: `dataclasses.fields` builds its tuple on every
# call, and every pose of every `/state` diff passes through here.
_FIELD_NAMES: dict[type, tuple[str, ...]] = {}
_PLAIN = (str, int, bool, type(None))


def to_jsonable(value: Any) -> Any:
    """Plain JSON data: dataclasses to dicts, datetimes to ISO 8601, NaN to None, UUIDs to str."""
    kind = type(value)
    if kind is float:
        return round(value, 6) if math.isfinite(value) else None
    if kind in _PLAIN:
        return value
    names = _FIELD_NAMES.get(kind) or _dataclass_fields(value)
    if names:
        return {name: to_jsonable(getattr(value, name)) for name in names}
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, datetime):
        return value.isoformat()
    if isinstance(value, float):
        return round(value, 6) if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if value is None or isinstance(value, str | int | bool):
        return value
    return str(value)


def _dataclass_fields(value: Any) -> tuple[str, ...]:
    """A dataclass instance's field names (remembered for its type); () for anything else."""
    if not dataclasses.is_dataclass(value) or isinstance(value, type):
        return ()
    names = _FIELD_NAMES[type(value)] = tuple(f.name for f in dataclasses.fields(value))
    return names


def tracked_pose_fields(
    pose: Pose2D | None, pose_t: float | None, seen_t: float | None
) -> dict[str, Any]:
    """A robot's pose as `/game` sends it (a snapshot's player row, the `pose` message): `pose`
    [x, y, yaw] in mm and mrad steps, `pose_t` the time it is for, `seen_t` the capture time of the
    newest camera frame in it."""
    return {
        "pose": None if pose is None else [round(pose.x, 3), round(pose.y, 3), round(pose.yaw, 3)],
        "pose_t": None if pose_t is None else round(pose_t, 6),
        "seen_t": None if seen_t is None else round(seen_t, 6),
    }
