"""The channels of an arena recording and the JSON schemas Foxglove reads them with."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

_NUMBER = {"type": "number"}
_TIME = {"type": "number", "description": "seconds on the arena's clock"}


@dataclass(frozen=True)
class Channel:
    """An MCAP channel: its topic and the JSON schema of its messages."""

    topic: str
    schema_name: str
    schema: dict[str, Any]

    def schema_bytes(self) -> bytes:
        """The schema as MCAP stores it (compact JSON, `jsonschema` encoding)."""
        return json.dumps(self.schema, separators=(",", ":")).encode()


POSES = Channel(
    "/poses",
    "arena.RobotPose",
    {
        "title": "arena.RobotPose",
        "description": "A tracked robot pose, as the arena published it",
        "type": "object",
        "properties": {
            "robot": {"type": "string"},
            "marker_id": {"type": "integer"},
            "pose": {
                "type": "object",
                "properties": {"x": _NUMBER, "y": _NUMBER, "yaw": _NUMBER},
                "description": "metres and radians in the world frame",
            },
            "source": {"type": "string", "enum": ["camera", "odometry", "fused"]},
            "t": {**_TIME, "description": "the time the pose is for (arena clock, s)"},
            "seen_t": {
                "type": ["number", "null"],
                "description": "capture time of the newest camera frame in it (arena clock, s)",
            },
            "stale": {"type": "boolean"},
        },
        "required": ["robot", "pose", "source", "t"],
    },
)
DRIVE = Channel(
    "/drive",
    "arena.DriveCommand",
    {
        "title": "arena.DriveCommand",
        "description": "A drive command sent to a robot (wheel speeds in rad/s)",
        "type": "object",
        "properties": {
            "robot": {"type": "string"},
            "left": _NUMBER,
            "right": _NUMBER,
            "ttl_s": _NUMBER,
            "t": _TIME,
        },
        "required": ["robot", "left", "right"],
    },
)
GAME = Channel(
    "/game",
    "arena.GameFrame",
    {
        "title": "arena.GameFrame",
        "description": "A game tick: its events, and the whole snapshot when one is due",
        "type": "object",
        "properties": {
            "tick": {"type": "integer"},
            "events": {"type": "array", "items": {"type": "object"}},
            "summary": {"type": "object", "description": "what GET /api/game answered"},
            "snapshot": {"type": ["object", "null"]},
        },
        "required": ["tick", "events"],
    },
)
GAME_WORLD = Channel(
    "/game/world",
    "arena.GameWorld",
    {
        "title": "arena.GameWorld",
        "description": "A game's static world (bounds, obstacles), as the players were sent it",
        "type": "object",
    },
)
KIOSK = Channel(
    "/kiosk",
    "arena.KioskScores",
    {
        "title": "arena.KioskScores",
        "description": "The high-score boards and statistics, as the kiosk was sent them",
        "type": "object",
        "properties": {"boards": {"type": "object"}, "statistics": {"type": ["object", "null"]}},
    },
)
CAMERA_INFO_SCHEMA: dict[str, Any] = {
    "title": "arena.CameraInfo",
    "description": "A robot camera's intrinsics and mount for its stream's size, as the player "
    "view was sent them",
    "type": "object",
    "properties": {"robot": {"type": "string"}, "width": {"type": "integer"}},
}
# Foxglove's own schema, so its image panel shows the cameras as they are (JPEG, base64 in JSON).
# A robot's frames also carry `pose` (its tracked pose at the capture, or null) and `t` (the
# capture time on the arena's clock): properties beyond the schema's, which Foxglove leaves alone.
COMPRESSED_IMAGE_SCHEMA: dict[str, Any] = {
    "title": "foxglove.CompressedImage",
    "description": "A compressed image",
    "$comment": "Foxglove's schema (foxglove-sdk, schemas/jsonschema/CompressedImage.json)",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "title": "time",
            "properties": {
                "sec": {"type": "integer", "minimum": 0},
                "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
            },
        },
        "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string"},
    },
    "required": ["timestamp", "frame_id", "data", "format"],
}
ROBOT_CAMERA_PREFIX = "/robots/"


def camera_channel(camera: str) -> Channel:
    """The channel of one overhead camera's JPEG frames, as Foxglove's image panel reads them."""
    return Channel(f"/cameras/{camera}", "foxglove.CompressedImage", COMPRESSED_IMAGE_SCHEMA)


def robot_camera_channel(robot: str) -> Channel:
    """The channel of one robot's own camera frames (what its player saw)."""
    return Channel(
        f"{ROBOT_CAMERA_PREFIX}{robot}/camera", "foxglove.CompressedImage", COMPRESSED_IMAGE_SCHEMA
    )


def robot_camera_info_channel(robot: str) -> Channel:
    """The channel of one robot camera's intrinsics (latched: one a file, and one a new size)."""
    return Channel(
        f"{ROBOT_CAMERA_PREFIX}{robot}/camera_info", "arena.CameraInfo", CAMERA_INFO_SCHEMA
    )
