"""The pages' JSDoc wire types (web/shared/wire.js) name exactly what the server sends.

`tsc --checkJs` holds the pages to these types; this holds the types to the server: each typedef's
properties against the keys of the real objects made by the code that sends them.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from arena.access.seats import Seat
from arena.config import RobotConfig
from arena.game import Obstacle, api_game, snapshot, world_snapshot
from arena.game import events as game_events
from arena.hub.camera_info import camera_info
from arena.hub.game_push import pose_message, seat_row
from arena.model.jsonable import to_jsonable
from arena.model.types import Pose2D, PoseSource, RobotPose
from arena.robots.state import LinkState
from arena.store.models import HighScore, Statistics
from arena.vision.pipeline import CameraStats
from tests.game_kit import aiming_bot, run, running, settings

WIRE = Path(__file__).resolve().parent.parent / "web" / "shared" / "wire.js"
_TYPEDEF = re.compile(r"@typedef \{object\} (\w+)(.*?)\*/", re.S)
_NAME = re.compile(r"\s*\[?(\w+)")


def _properties(body: str) -> set[str]:
    """The names of a typedef's `@property {type} name` lines (types may nest braces)."""
    names = set()
    for part in body.split("@property {")[1:]:
        depth, end = 1, 0
        while depth:
            depth += {"{": 1, "}": -1}.get(part[end], 0)
            end += 1
        match = _NAME.match(part, end)
        assert match, part
        names.add(match.group(1))
    return names


def typedefs() -> dict[str, set[str]]:
    """{typedef name: its property names} of wire.js's object typedefs."""
    text = WIRE.read_text(encoding="utf-8")
    return {name: _properties(body) for name, body in _TYPEDEF.findall(text)}


TYPES = typedefs()


def test_the_typedefs_are_read() -> None:
    assert {"GameSnapshot", "GameWorld", "GameEvent", "PoseMessage", "KioskScores"} <= set(TYPES)
    assert "countdown_s" in TYPES["GameSnapshot"] and "boards" in TYPES["KioskScores"]


def test_a_snapshot_its_rows_the_world_and_the_summary_match_their_types() -> None:
    game = settings(obstacles=(Obstacle.box(2.0, 1.0, 0.2, 0.4), Obstacle.cylinder(1.0, 1.5, 0.2)))
    a = Pose2D(1.5, 1.0, 0.0)
    state, _ = run(running(game, {"a": a}, quiet=False), aiming_bot("a", a), 6.0)
    snap = snapshot(state)
    assert set(snap) == TYPES["GameSnapshot"]
    assert set(snap["players"][0]) == TYPES["SnapshotPlayer"]
    assert set(snap["zombies"]) == TYPES["ZombieColumns"]
    assert set(snap["bullets"]) == TYPES["BulletColumns"]
    for pickup in snap["pickups"]:
        assert set(pickup) == TYPES["Pickup"]
    assert set(api_game(state)) == TYPES["GameSummary"]
    world = world_snapshot(state.world)
    assert set(world) == TYPES["GameWorld"]
    assert {key for o in world["obstacles"] for key in o} == TYPES["WorldObstacle"]


def test_every_event_field_is_a_property_of_game_event() -> None:
    fields = {"type", "register"}  # a game_over also carries its register link
    for value in vars(game_events).values():
        if isinstance(value, type) and issubclass(value, game_events.Event):
            fields |= {f.name for f in dataclasses.fields(value)}
    assert fields == TYPES["GameEvent"]


@pytest.mark.parametrize(
    ("typedef", "keys"),
    [
        ("TrackedPose", {f.name for f in dataclasses.fields(RobotPose)}),
        ("LinkState", {f.name for f in dataclasses.fields(LinkState)}),
        ("CameraStats", {f.name for f in dataclasses.fields(CameraStats)}),
        ("HighScore", {f.name for f in dataclasses.fields(HighScore)}),
        ("Statistics", {f.name for f in dataclasses.fields(Statistics)}),
    ],
)
def test_the_value_objects_sent_as_they_are_match_their_types(typedef: str, keys: set) -> None:
    assert keys == TYPES[typedef]


def test_the_pose_message_and_a_seat_row_match_their_types() -> None:
    pose = RobotPose("r1", 4, Pose2D(0.5, 0.25, 0.1), 12.0, PoseSource.FUSED, seen_t=11.9)
    assert set(pose_message(pose)) == TYPES["PoseMessage"]
    assert set(to_jsonable(pose)) == TYPES["TrackedPose"]
    assert set(to_jsonable(pose)["pose"]) == {"x", "y", "yaw"}
    assert (
        set(seat_row(Seat(token="t", player="p1", robot="r1", claimed_at=0.0))) == TYPES["SeatRow"]
    )


def test_the_relay_s_camera_info_matches_its_type() -> None:
    robot = RobotConfig(
        name="r1",
        marker_id=4,
        marker_size_m=0.1,
        wheel_radius_m=0.03,
        wheel_distance_m=0.12,
        agent_id=1,
    )
    info = camera_info(robot, None, 640, 480)
    assert set(info) == TYPES["CameraInfo"]
    assert info["intrinsics"] is None and "camera_calibration" in info["reason"]
