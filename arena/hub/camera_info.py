"""What a browser needs to draw over a robot's video: intrinsics at the stream's size, the mount.

`camera_info(robot, model, width, height)` is the `camera_info` message of the video relay (and
the camera part of a player's join message, which `web/play/snapshot.js`'s `cameraFromWelcome`
reads): plain types in arena.model.fpv's camera convention.
"""

from __future__ import annotations

import logging
from typing import Any

from arena.config import RobotConfig
from arena.config.calibration import CalibrationError
from arena.model.fpv import Intrinsics
from arena.vision.camera_model import CameraModel, FrameSizeError

_LOGGER = logging.getLogger(__name__)


def stream_intrinsics(model: CameraModel, width: int, height: int) -> Intrinsics:
    """A calibration scaled to a stream of width x height; ValueError when it does not fit
    (another aspect ratio, or a distortion model beyond k1 k2 p1 p2 k3)."""
    scaled = model.for_size(width, height)
    return Intrinsics.from_matrix(scaled.matrix, scaled.dist, width, height)


def camera_info(
    robot: RobotConfig, model: CameraModel | None, width: int, height: int
) -> dict[str, Any]:
    """`{robot, width, height, intrinsics, reason, mount, latency_s}`.

    `intrinsics` is `Intrinsics.message()` at width x height, or None with `reason` saying why
    (no calibration, or one that does not fit the stream); `mount` is `RobotConfig.camera_mount()`:
    `{forward, right, height, pitch}`, height above the floor (`marker_height_m` + `up`).
    """
    intrinsics, reason = None, ""
    if model is None:
        reason = f"robot {robot.name} has no camera_calibration"
    else:
        try:
            intrinsics = stream_intrinsics(model, width, height).message()
        except (CalibrationError, FrameSizeError, ValueError) as err:
            reason = str(err)
            _LOGGER.warning("robot %s: camera intrinsics: %s", robot.name, reason)
    mount = robot.camera_mount()
    return {
        "robot": robot.name,
        "width": width,
        "height": height,
        "intrinsics": intrinsics,
        "reason": reason,
        "mount": {
            "forward": mount.forward,
            "right": mount.right,
            "height": mount.height,
            "pitch": mount.pitch,
        },
        "latency_s": robot.camera_latency_s,
    }
