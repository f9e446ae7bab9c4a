"""Value objects as plain JSON data, for every place that sends them to a browser."""

from __future__ import annotations

import dataclasses
import enum
import math
from datetime import datetime
from typing import Any


def to_jsonable(value: Any) -> Any:
    """Plain JSON data: dataclasses to dicts, datetimes to ISO 8601, NaN to None, UUIDs to str."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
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
