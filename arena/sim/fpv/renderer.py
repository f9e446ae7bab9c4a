"""First-person frames: what a simulated robot's phone camera sees from its pose.

Per frame: the top-down floor texture is warped into an ideal (undistorted) canvas through the
floor-plane homography, the wall above the horizon is copied in, other robots are filled in as
projected box faces (far to near), then one remap with precomputed tables applies the lens
distortion; a little noise and JPEG finish it. The geometry is arena.model.fpv's, exactly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

from arena.model.fpv import (
    CameraMount,
    Intrinsics,
    camera_centre,
    clip_near,
    floor_homography,
    world_to_camera,
)
from arena.model.geometry import RigidTransform, intersect_rays_with_plane
from arena.model.types import Pose2D
from arena.sim.fpv.floor import SHIFT, FloorTexture
from arena.sim.fpv.world import RobotBox
from arena.sim.render import PinholeCanvas

NEAR_M = 0.005
NOISE_FRAMES = 4
LIGHT = np.array([0.4, 0.3, 0.87])  # from above, a little to the side
# The box corners: bottom four then top four, counter-clockwise seen from above.
_UNIT_BOX = np.array(
    [
        [1, 1, 0],
        [-1, 1, 0],
        [-1, -1, 0],
        [1, -1, 0],
        [1, 1, 1],
        [-1, 1, 1],
        [-1, -1, 1],
        [1, -1, 1],
    ],
    dtype=np.float64,
)
_FACES = ((4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7))
_NORMALS = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0], [0, -1, 0], [1, 0, 0]], dtype=np.float64)


class FpvRenderer:
    """Renders one robot camera's 640x480-style frames; build once, then a few ms per frame."""

    def __init__(
        self,
        floor: FloorTexture,
        intrinsics: Intrinsics,
        mount: CameraMount,
        noise_sigma: float = 2.5,
        jpeg_quality: int = 80,
        seed: int = 0,
        far_supersample: int = 2,
    ) -> None:
        """Precompute the ideal canvas, its distortion tables, the wall and the noise frames.

        `far_supersample` (1, 2, 4, ...) is how many floor rows at most are warped per image row
        where the floor is foreshortened: 4 antialiases the far floor best, 1 is the fastest.
        """
        if far_supersample < 1:
            raise ValueError(f"far_supersample must be >= 1, not {far_supersample}")
        self.far_supersample = far_supersample
        self.floor, self.intrinsics, self.mount = floor, intrinsics, mount
        self.jpeg_quality = jpeg_quality
        intr = intrinsics
        canvas = PinholeCanvas(
            intr.matrix, intr.dist, intr.width, intr.height, RigidTransform.identity()
        )
        self.size = canvas.size1  # (width, height) of the ideal canvas
        self.canvas_matrix = intr.matrix.copy()
        self.canvas_matrix[:2, 2] -= canvas.origin
        self._maps = cv2.convertMaps(canvas.map_x, canvas.map_y, cv2.CV_16SC2)
        # The horizon is a horizontal line in the ideal image (the camera never rolls): rays
        # through rows above it never meet the floor.
        horizon = self.canvas_matrix[1, 2] + intr.fy * math.tan(mount.pitch)
        self._floor_row = int(np.clip(math.floor(horizon) + 1, 0, self.size[1]))
        self._wall = self._paint_wall()
        self._bands = [
            (r0, r1, k, np.empty(((r1 - r0) * k, self.size[0], 3), np.uint8) if k > 1 else None)
            for r0, r1, k in self._row_bands()
        ]
        rng = np.random.default_rng(seed)
        shape = (intr.height, intr.width, 3)
        noise = [rng.normal(0.0, noise_sigma, shape) for _ in range(NOISE_FRAMES)]
        self._noise = [
            (np.clip(n, 0, 255).astype(np.uint8), np.clip(-n, 0, 255).astype(np.uint8))
            for n in noise
        ]
        self._frames = 0

    def _row_bands(self) -> list[tuple[int, int, int]]:
        """Floor rows grouped by vertical supersampling (r0, r1, k): far rows squeeze many
        texels into one pixel, so they are warped k times as tall and averaged down (an
        anisotropic filter: along the view only, where the floor is foreshortened)."""
        rows = np.arange(self._floor_row, self.size[1] + 1, dtype=np.float64)
        m = self.canvas_matrix
        normalized = np.column_stack([np.zeros(len(rows)), (rows - m[1, 2]) / m[1, 1]])
        floor = intersect_rays_with_plane(
            normalized, world_to_camera(Pose2D(0.0, 0.0, 0.0), self.mount), 0.0
        )
        step = np.linalg.norm(np.diff(floor[:, :2], axis=0), axis=1) * self.floor.world.px_per_m
        step = np.nan_to_num(step, nan=np.inf)
        factors = np.minimum(2 ** np.ceil(np.log2(np.clip(step, 1.0, None))), self.far_supersample)
        bands: list[tuple[int, int, int]] = []
        for row, k in zip(
            rows[:-1].astype(int).tolist(), factors.astype(int).tolist(), strict=True
        ):
            if bands and bands[-1][2] == k:
                bands[-1] = (bands[-1][0], row + 1, k)
            else:
                bands.append((row, row + 1, k))
        return bands

    def _paint_wall(self) -> np.ndarray:
        """Above the horizon: a dim wall, lighter towards the floor."""
        rows = max(self._floor_row, 1)
        ramp = np.linspace(0.55, 1.0, rows, dtype=np.float32)[:, None, None]
        base = np.array([150, 140, 125], np.float32)
        wall = np.broadcast_to(ramp * base, (rows, self.size[0], 3))
        return np.ascontiguousarray(wall.astype(np.uint8))

    def ideal(self, pose: Pose2D, others: Sequence[RobotBox] = ()) -> np.ndarray:
        """The undistorted canvas (BGR) of the camera on a robot at `pose`."""
        width, height = self.size
        canvas = np.empty((height, width, 3), np.uint8)
        row = self._floor_row
        canvas[:row] = self._wall[:row]
        if row < height:
            floor_to_canvas = (
                floor_homography(pose, self.mount, self.canvas_matrix) @ self.floor.to_world
            )
            for r0, r1, k, tall in self._bands:
                # Canvas row y is band row k (y - r0 + 1/2) - 1/2: k rows centred on each.
                shift = np.array([[1.0, 0, 0], [0, k, k * (0.5 - r0) - 0.5], [0, 0, 1.0]])
                out = canvas[r0:r1] if tall is None else tall
                cv2.warpPerspective(
                    self.floor.image, shift @ floor_to_canvas, (width, out.shape[0]), dst=out,
                    flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                    borderValue=self.floor.outside_colour,
                )  # fmt: skip
                if tall is not None:
                    cv2.resize(
                        tall, (width, r1 - r0), dst=canvas[r0:r1], interpolation=cv2.INTER_AREA
                    )
        if others:
            self._draw_boxes(canvas, pose, others)
        return canvas

    def render(self, pose: Pose2D, others: Sequence[RobotBox] = ()) -> np.ndarray:
        """The distorted, slightly noisy BGR frame (intrinsics' width x height)."""
        map1, map2 = self._maps
        image = cv2.remap(self.ideal(pose, others), map1, map2, cv2.INTER_LINEAR)
        plus, minus = self._noise[self._frames % NOISE_FRAMES]
        self._frames += 1
        cv2.add(image, plus, dst=image)
        cv2.subtract(image, minus, dst=image)
        return image

    def jpeg(self, pose: Pose2D, others: Sequence[RobotBox] = ()) -> bytes:
        """One JPEG frame, as the phone app would send it."""
        ok, data = cv2.imencode(
            ".jpg", self.render(pose, others), [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality]
        )
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        return data.tobytes()

    def _draw_boxes(self, canvas: np.ndarray, pose: Pose2D, others: Sequence[RobotBox]) -> None:
        """Fill the visible faces of every other robot, the farthest first."""
        centre = camera_centre(pose, self.mount)
        to_camera = world_to_camera(pose, self.mount)
        order = sorted(
            others, key=lambda b: -math.hypot(b.pose.x - centre[0], b.pose.y - centre[1])
        )
        for box in order:
            c, s = math.cos(box.pose.yaw), math.sin(box.pose.yaw)
            rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            scale = np.array([box.length / 2, box.width / 2, box.height])
            corners = (_UNIT_BOX * scale) @ rot.T + [box.pose.x, box.pose.y, 0.0]
            cam = to_camera.apply(corners)
            normals = _NORMALS @ rot.T
            for face, normal in zip(_FACES, normals, strict=True):
                # Back faces point away from the camera centre.
                if normal @ (centre - corners[face[0]]) <= 0:
                    continue
                polygon = clip_near(cam[list(face)], NEAR_M)
                if len(polygon) < 3:
                    continue
                pixels = (
                    polygon[:, :2]
                    / polygon[:, 2:3]
                    * [self.canvas_matrix[0, 0], self.canvas_matrix[1, 1]]
                )
                pixels += self.canvas_matrix[:2, 2]
                shade = 0.55 + 0.45 * max(0.0, float(normal @ LIGHT))
                colour = tuple(min(255, int(v * shade)) for v in box.colour)
                pts = np.round(pixels * (1 << SHIFT)).astype(np.int32)
                cv2.fillConvexPoly(canvas, pts, colour, lineType=cv2.LINE_AA, shift=SHIFT)
