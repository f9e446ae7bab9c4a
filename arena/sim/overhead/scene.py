"""Synthetic overhead-camera scenes: floor markers and driving robots, with truth and odometry.

A scene is a calibrated 1920x1080 camera ~2 m up, tilted ~10°, with mild barrel distortion,
looking at a textured floor with the world markers and robots carrying markers on top. Frames get
motion blur (sub-exposure averaging), uneven light, Gaussian noise and JPEG compression.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from arena.model.dictionaries import get_dictionary
from arena.model.geometry import RigidTransform
from arena.model.types import Pose2D, wrap_angle
from arena.sim.motion.trajectory import DriveSegment, ScriptedRobot
from arena.sim.render import (
    SUPERSAMPLE,
    Patch,
    PinholeCanvas,
    bounding_box,
    draw_patch,
    draw_polygon,
    floor_texture,
    light_field,
)
from arena.vision.camera_model import CameraModel

__all__ = [
    "DriveSegment",
    "FloorMarker",
    "SceneRenderer",
    "SceneSpec",
    "ScriptedRobot",
    "marker_tile",
]


@dataclass(frozen=True)
class FloorMarker:
    """A marker printed flat on the floor (world markers and distractors)."""

    marker_id: int
    x: float
    y: float
    size_m: float
    yaw: float = 0.0


@dataclass(frozen=True)
class SceneSpec:
    """Everything that defines a scene; the defaults are the issue's benchmark conditions."""

    width: int = 1920
    height: int = 1080
    focal_px: float = 1400.0
    dist: tuple[float, ...] = (-0.06, 0.015, 0.0004, -0.0003, 0.0)
    camera_height_m: float = 2.0
    tilt_deg: float = 10.0
    roll_deg: float = 1.5
    look_at: tuple[float, float] = (0.0, 0.0)
    dictionary: str = "DICT_4X4_1000"
    floor_markers: tuple[FloorMarker, ...] = (FloorMarker(10, 0.0, 0.0, 0.15),)
    robots: tuple[ScriptedRobot, ...] = ()
    noise_sigma: float = 5.0
    exposure_s: float = 1 / 30
    jpeg_quality: int = 70
    seed: int = 1202

    def camera_model(self) -> CameraModel:
        """The true intrinsics (the 'calibration' written next to the frames)."""
        matrix = np.array(
            [
                [self.focal_px, 0, (self.width - 1) / 2 + 6.5],
                [0, self.focal_px * 1.0015, (self.height - 1) / 2 - 4.0],
                [0, 0, 1],
            ]
        )
        return CameraModel(matrix, np.array(self.dist), self.width, self.height)

    def world_to_camera(self) -> RigidTransform:
        """Camera extrinsics: above `look_at`, tilted about the image x axis, slightly rolled."""
        down = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # image up = world +y
        tilt, roll = math.radians(self.tilt_deg), math.radians(self.roll_deg)
        rx = cv2.Rodrigues(np.array([tilt, 0, 0]))[0]
        rz = cv2.Rodrigues(np.array([0, 0, roll]))[0]
        rotation = rz @ rx @ down
        axis = rotation[2]  # optical axis in world coordinates
        target = np.array([*self.look_at, 0.0])
        dist_along = self.camera_height_m / -axis[2]
        centre = target - axis * dist_along
        return RigidTransform(rotation, -rotation @ centre)


def marker_tile(
    dictionary: str,
    marker_id: int,
    px_per_cell: int,
    margin_cells: int = 1,
) -> np.ndarray:
    """The printed marker with a white margin of `margin_cells` cells, uint8."""
    bits = get_dictionary(dictionary).markerSize + 2
    core = cv2.aruco.generateImageMarker(get_dictionary(dictionary), marker_id, bits * px_per_cell)
    pad = margin_cells * px_per_cell
    return cv2.copyMakeBorder(core, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)


class SceneRenderer:
    """Renders frames of a SceneSpec; set up once (a second or two), then ~tens of ms a frame."""

    def __init__(self, spec: SceneSpec) -> None:
        """Precompute the lens maps, the static floor at 2x and the robot marker tiles."""
        self.spec = spec
        self.model = spec.camera_model()
        self.extrinsics = spec.world_to_camera()
        rng = np.random.default_rng(spec.seed)
        self._rng = rng
        self.canvas = PinholeCanvas(
            self.model.matrix, self.model.dist, spec.width, spec.height, self.extrinsics
        )
        self._floor = self._render_floor(rng)
        self._light = light_field(spec.width, spec.height, rng)
        cells = get_dictionary(spec.dictionary).markerSize + 2
        self._tiles = {}
        for robot in spec.robots:
            px = max(
                4,
                round(
                    self._px_per_metre(robot.marker_height_m) * robot.marker_size_m / cells * 0.8
                ),
            )
            self._tiles[robot.name] = marker_tile(spec.dictionary, robot.marker_id, px)
        self._noise = np.empty((spec.height, spec.width), np.float32)
        cv2.setRNGSeed(spec.seed)

    def _px_per_metre(self, z: float) -> float:
        """Approximate 2x-canvas pixels per metre on the plane z near the image centre."""
        centre = self.extrinsics.inverse().translation
        return self.spec.focal_px * SUPERSAMPLE / max(centre[2] - z, 0.1)

    def _render_floor(self, rng: np.random.Generator) -> np.ndarray:
        """The floor (texture and floor markers) as seen by the ideal camera at 2x."""
        w2, h2 = self.canvas.size2
        texture = floor_texture(rng)
        # The texture tiles a 3.2 m square around the view target, ~3 mm a texel.
        tx, ty = self.spec.look_at
        floor = np.full((h2, w2), 128, np.uint8)
        tile = Patch(texture, tx, ty, 0.0, 0.0, 3.2)
        cv2.warpPerspective(
            texture,
            self.canvas.patch_homography(tile),
            (w2, h2),
            dst=floor,
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )
        cells = get_dictionary(self.spec.dictionary).markerSize + 2
        for fm in self.spec.floor_markers:
            px = max(4, round(self._px_per_metre(0.0) * fm.size_m / cells * 0.8))
            image = marker_tile(self.spec.dictionary, fm.marker_id, px)
            side = fm.size_m * image.shape[0] / (cells * px)
            draw_patch(floor, self.canvas, Patch(image, fm.x, fm.y, fm.yaw, 0.0, side))
        return floor

    def _draw_robot(
        self, tile: np.ndarray, origin: tuple[int, int], robot: ScriptedRobot, pose: Pose2D
    ) -> None:
        """Draw one robot (box sides, top plate, marker) into a tile of the 2x canvas."""
        half = robot.body_m / 2
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        local = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
        xy = local @ np.array([[c, s], [-s, c]]) + [pose.x, pose.y]
        h = robot.marker_height_m
        base = np.column_stack([xy, np.zeros(4)])
        top = np.column_stack([xy, np.full(4, h - 0.002)])
        box = self.canvas.project(np.vstack([base, top]))
        draw_polygon(tile, box, 45, origin)
        draw_polygon(tile, self.canvas.project(top), 70, origin)
        image = self._tiles[robot.name]
        cells = get_dictionary(self.spec.dictionary).markerSize + 2
        side = robot.marker_size_m * (cells + 2) / cells  # the tile has a 1-cell white margin
        # The marker's +y is the robot's forward, so the marker yaw is the robot yaw - 90°.
        draw_patch(
            tile, self.canvas, Patch(image, pose.x, pose.y, pose.yaw - math.pi / 2, h, side), origin
        )

    def render(self, t: float) -> np.ndarray:
        """The 1080p BGR frame at time t (mid-exposure), before JPEG compression."""
        canvas2 = self._floor.copy()
        exposure = self.spec.exposure_s
        for robot in self.spec.robots:
            steps = self._blur_steps(robot, t)
            times = t + exposure * (np.arange(steps) + 0.5 - steps / 2) / steps
            poses = [robot.pose(float(ti)) for ti in times]
            r = robot.body_m
            pts = []
            for p in poses:
                for z in (0.0, robot.marker_height_m):
                    pts.append([p.x - r, p.y - r, z])
                    pts.append([p.x + r, p.y + r, z])
                    pts.append([p.x - r, p.y + r, z])
                    pts.append([p.x + r, p.y - r, z])
            box = bounding_box(self.canvas.project(np.array(pts)), canvas2.shape)
            if box is None:
                continue
            x0, y0, x1, y1 = box
            acc = np.zeros((y1 - y0, x1 - x0), np.float32)
            for p in poses:
                tile = self._floor[y0:y1, x0:x1].copy()
                self._draw_robot(tile, (x0, y0), robot, p)
                acc += tile
            canvas2[y0:y1, x0:x1] = np.clip(acc / steps + 0.5, 0, 255).astype(np.uint8)
        image = self.canvas.finish(canvas2).astype(np.float32)
        image *= self._light
        cv2.randn(self._noise, 0.0, self.spec.noise_sigma)  # type: ignore[call-overload]  # OpenCV's stubs want arrays for mean and sigma; numbers work
        image += self._noise
        gray = np.clip(image + 0.5, 0, 255).astype(np.uint8)
        return cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)

    def _blur_steps(self, robot: ScriptedRobot, t: float) -> int:
        """Sub-exposure samples so that consecutive ones are < ~1 px (2x) apart."""
        a, b = robot.pose(t - self.spec.exposure_s / 2), robot.pose(t + self.spec.exposure_s / 2)
        travel = math.hypot(b.x - a.x, b.y - a.y) + abs(wrap_angle(b.yaw - a.yaw)) * robot.body_m
        return max(1, min(24, math.ceil(travel * self._px_per_metre(robot.marker_height_m))))

    def encode(self, image: np.ndarray) -> bytes:
        """JPEG-compress a frame at the scene's quality."""
        ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.spec.jpeg_quality])
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        return data.tobytes()

    def visible(self, robot: ScriptedRobot, pose: Pose2D, border_px: float = 8.0) -> bool:
        """Whether all four marker corners project inside the frame with a margin."""
        half = robot.marker_size_m / 2
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        local = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
        xy = local @ np.array([[c, s], [-s, c]]) + [pose.x, pose.y]
        pts = np.column_stack([xy, np.full(4, robot.marker_height_m)])
        rvec, tvec = self.extrinsics.rvec_tvec()
        px, _ = cv2.projectPoints(pts, rvec, tvec, self.model.matrix, self.model.dist)
        px = px.reshape(-1, 2)
        return bool(
            np.all(px >= border_px)
            and np.all(px[:, 0] < self.spec.width - border_px)
            and np.all(px[:, 1] < self.spec.height - border_px)
        )
