"""Value objects as plain JSON data (what every page receives)."""

from __future__ import annotations

import json
import math
import uuid
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np

from arena.model.jsonable import to_jsonable
from arena.model.types import Pose2D, PoseSource, RobotPose


@dataclass(frozen=True)
class _Row:
    name: str
    when: datetime
    values: tuple[float, ...]
    extra: dict[int, object]


def test_a_robot_pose_becomes_nested_plain_data() -> None:
    pose = RobotPose("r1", 11, Pose2D(0.1234567891, -2.0, math.pi), 12.0000004, PoseSource.FUSED)
    assert to_jsonable(pose) == {
        "robot": "r1",
        "marker_id": 11,
        "pose": {"x": 0.123457, "y": -2.0, "yaw": 3.141593},
        "t": 12.0,
        "source": "fused",
        "stale": False,
        "seen_t": None,
    }
    # The second time (field names cached per type) gives the same.
    assert to_jsonable(pose) == to_jsonable(pose)


def test_every_kind_of_value_is_json() -> None:
    when = datetime(2026, 12, 25, 11, 0, tzinfo=UTC)
    key = uuid.UUID(int=7)
    row = _Row("a", when, (1.0, math.nan, math.inf), {3: [np.float64(0.1234567), True, key]})
    plain = to_jsonable(row)
    assert plain == {
        "name": "a",
        "when": "2026-12-25T11:00:00+00:00",
        "values": [1.0, None, None],
        "extra": {"3": [0.123457, True, str(key)]},
    }
    json.dumps(plain, allow_nan=False)  # nothing JSON cannot carry
    assert to_jsonable(_Row) == str(_Row)  # a dataclass type is not an instance
