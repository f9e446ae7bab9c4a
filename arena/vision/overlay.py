"""A diagnostic picture: the undistorted frame with detected markers, robot poses and world axes."""

from __future__ import annotations

import cv2
import numpy as np

from arena.vision.camera_model import CameraModel
from arena.vision.status import status_text
from arena.vision.world import WorldFrame

_AXIS_M = 0.2
_RED, _GREEN, _BLUE, _YELLOW = (0, 0, 255), (0, 200, 0), (255, 80, 0), (0, 220, 255)


def draw_overlay(
    image: np.ndarray, result: object, world: WorldFrame | None, camera_model: CameraModel
) -> np.ndarray:
    """Undistort `image` and draw `result`'s markers (ids, forward arrows), poses and world axes.

    `result` is a FrameResult (typed loosely to keep this module free of the processor).
    """
    bgr = image if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    h, w = bgr.shape[:2]
    model = camera_model.for_size(w, h)
    out = cv2.undistort(bgr, model.matrix, model.dist, None, model.matrix)
    for obs in getattr(result, "observations", ()):
        corners = np.asarray(obs.corners, dtype=np.float64).reshape(-1, 1, 2)
        ideal = cv2.undistortPoints(corners, model.matrix, model.dist, P=model.matrix).reshape(
            -1, 2
        )
        cv2.polylines(
            out, [np.round(ideal * 16).astype(np.int32)], True, _GREEN, 2, cv2.LINE_AA, shift=4
        )
        centre = ideal.mean(axis=0)
        front = (ideal[0] + ideal[1]) / 2  # the marker's top edge: +y, the robot's forward
        cv2.arrowedLine(out, _pt(centre), _pt(front), _YELLOW, 2, cv2.LINE_AA, tipLength=0.3)
        cv2.putText(
            out,
            str(obs.marker_id),
            _pt(ideal[0] + np.array([0.0, -6.0])),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.6,
            _GREEN,
            2,
            cv2.LINE_AA,
        )
    by_id = {obs.marker_id: obs for obs in getattr(result, "observations", ())}
    for pose in getattr(result, "poses", ()):
        obs = by_id.get(pose.marker_id)
        if obs is None:
            continue
        corners = np.asarray(obs.corners, dtype=np.float64).reshape(-1, 1, 2)
        ideal = cv2.undistortPoints(corners, model.matrix, model.dist, P=model.matrix).reshape(
            -1, 2
        )
        label = (
            f"{pose.robot} x={pose.pose.x:.3f} y={pose.pose.y:.3f} "
            f"yaw={np.degrees(pose.pose.yaw):.1f}"
        )
        cv2.putText(
            out,
            label,
            _pt(ideal.max(axis=0) + np.array([4.0, 0.0])),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.5,
            _YELLOW,
            1,
            cv2.LINE_AA,
        )
    if world is not None:
        _draw_axes(out, world, model)
    status = getattr(result, "status", None)
    text = "" if status is None else status_text(status, getattr(result, "detail", ""))
    cv2.putText(out, text, (12, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.8, _YELLOW, 2, cv2.LINE_AA)
    return out


def _draw_axes(out: np.ndarray, world: WorldFrame, model: CameraModel) -> None:
    """World x (red), y (green) and z (blue) axes from the origin, 20 cm long."""
    rvec, tvec = world.world_to_camera.rvec_tvec()
    pts = np.array([[0, 0, 0], [_AXIS_M, 0, 0], [0, _AXIS_M, 0], [0, 0, _AXIS_M]], float)
    img, _ = cv2.projectPoints(pts, rvec, tvec, model.matrix, np.zeros(5))
    o, x, y, z = img.reshape(-1, 2)
    for end, colour, name in ((x, _RED, "x"), (y, _GREEN, "y"), (z, _BLUE, "z")):
        cv2.arrowedLine(out, _pt(o), _pt(end), colour, 3, cv2.LINE_AA, tipLength=0.15)
        cv2.putText(
            out,
            name,
            _pt(end + np.array([6.0, 6.0])),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.8,
            colour,
            2,
            cv2.LINE_AA,
        )


def _pt(p: np.ndarray) -> tuple[int, int]:
    """A pixel position as OpenCV drawing wants it."""
    return round(float(p[0])), round(float(p[1]))
