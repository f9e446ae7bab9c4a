"""A robot's first-person camera frame with painted floor landmarks, rendered by the sim's pinhole
renderer (exact planar homographies, then the lens distortion), for the player-view tests."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from arena.model.geometry import RigidTransform
from arena.sim.render import Patch, PinholeCanvas, draw_patch, floor_texture

WIDTH, HEIGHT = 640, 480
MATRIX = np.array([[520.0, 0, 331.5], [0, 515.0, 238.25], [0, 0, 1]])
DIST = np.array([-0.28, 0.09, 0.0012, -0.0008, -0.012])  # k1 k2 p1 p2 k3: a wide, barrel lens
OFFSET = {"forward": 0.075, "right": -0.05, "up": -0.055}
BASE_HEIGHT = 0.135  # the tracked point's height, that `up` counts from: camera at 8 cm


@dataclass(frozen=True)
class RobotPose:
    x: float
    y: float
    yaw: float


def intrinsics() -> dict:
    """The camera as the player page receives it on join."""
    k1, k2, p1, p2, k3 = (float(v) for v in DIST)
    return {"fx": MATRIX[0, 0], "fy": MATRIX[1, 1], "cx": MATRIX[0, 2], "cy": MATRIX[1, 2],
            "width": WIDTH, "height": HEIGHT,
            "dist": {"k1": k1, "k2": k2, "p1": p1, "p2": p2, "k3": k3}}  # fmt: skip


def world_to_camera(robot: RobotPose) -> RigidTransform:
    """OpenCV camera (x right, y down, z = robot forward) at the robot's pose plus the mount offset."""
    c, s = math.cos(robot.yaw), math.sin(robot.yaw)
    forward, right, down = np.array([c, s, 0.0]), np.array([s, -c, 0.0]), np.array([0, 0, -1.0])
    position = np.array([robot.x, robot.y, BASE_HEIGHT + OFFSET["up"]])
    position += OFFSET["forward"] * forward + OFFSET["right"] * right
    rotation = np.vstack([right, down, forward])
    return RigidTransform(rotation, -rotation @ position)


def view_matrix(view_w: int, view_h: int) -> np.ndarray:
    """The camera matrix of the undistorted view that covers view_w x view_h (page's cover fit)."""
    scale = max(view_w / WIDTH, view_h / HEIGHT)
    ox, oy = (view_w - scale * WIDTH) / 2, (view_h - scale * HEIGHT) / 2
    return np.array([
        [MATRIX[0, 0] * scale, 0, scale * (MATRIX[0, 2] + 0.5) - 0.5 + ox],
        [0, MATRIX[1, 1] * scale, scale * (MATRIX[1, 2] + 0.5) - 0.5 + oy],
        [0, 0, 1],
    ])  # fmt: skip


def project(points: np.ndarray, robot: RobotPose, matrix: np.ndarray, dist=None) -> np.ndarray:
    """World points (N, 3) to pixels through OpenCV's projectPoints."""
    rvec, tvec = world_to_camera(robot).rvec_tvec()
    dist = np.zeros(5) if dist is None else dist
    pixels, _ = cv2.projectPoints(np.asarray(points, float), rvec, tvec, matrix, dist)
    return pixels.reshape(-1, 2)


def landmark_disc(size: int = 64) -> np.ndarray:
    """A black disc on white: a painted floor landmark (texture of a square patch)."""
    image = np.full((size, size), 235, np.uint8)
    centre = (size - 1) * 8  # the middle of pixel centres 0 .. size-1, in 1/16 px (shift=4)
    cv2.circle(image, (centre, centre), size * 4, 15, -1, cv2.LINE_AA, shift=4)
    return image


def render_jpeg(
    robot: RobotPose, landmarks: list[tuple[float, float]], side: float = 0.04
) -> bytes:
    """The robot camera's JPEG: a textured floor with a dark disc painted at each landmark."""
    canvas = PinholeCanvas(MATRIX, DIST, WIDTH, HEIGHT, world_to_camera(robot))
    canvas2 = np.full((canvas.size2[1], canvas.size2[0]), 90, np.uint8)
    floor = floor_texture(np.random.default_rng(3), 128)
    # The floor: 0.25 m tiles up to 2.5 m around the robot, those wholly in front of the camera.
    for i in range(-10, 10):
        for j in range(-10, 10):
            tile = Patch(floor, robot.x + (i + 0.5) * 0.25, robot.y + (j + 0.5) * 0.25, 0, 0, 0.25)
            if _in_front(tile, robot):
                draw_patch(canvas2, canvas, tile)
    disc = landmark_disc()
    for x, y in landmarks:
        draw_patch(canvas2, canvas, Patch(disc, x, y, 0.0, 0.0, side))
    image = canvas.finish(canvas2.astype(np.float32))
    ok, jpeg = cv2.imencode(
        ".jpg", np.clip(image, 0, 255).astype(np.uint8), [cv2.IMWRITE_JPEG_QUALITY, 90]
    )
    assert ok
    return jpeg.tobytes()


def _in_front(tile: Patch, robot: RobotPose) -> bool:
    """Whether a floor tile's every corner is in front of the camera (a homography needs that)."""
    h = tile.side / 2
    corners = np.array([[tile.x + sx * h, tile.y + sy * h, 0] for sx in (-1, 1) for sy in (-1, 1)])
    return bool((world_to_camera(robot).apply(corners)[:, 2] > 0.02).all())
