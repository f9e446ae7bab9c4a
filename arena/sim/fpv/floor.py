"""The arena floor painted once, top-down, as a colour texture that every robot camera warps."""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

from arena.model.dictionaries import get_dictionary
from arena.sim.fpv.world import FpvWorld, Landmark
from arena.sim.overhead.scene import FloorMarker, marker_tile
from arena.sim.render import floor_texture

FLOOR_TINT = np.array([0.88, 0.95, 1.0])  # warm light grey inside the bounds
OUTSIDE_TINT = np.array([0.55, 0.55, 0.52])  # darker concrete beyond them
TAPE = (235, 235, 235)
GRID_SHADE = 0.82
SHIFT = 4  # subpixel bits for OpenCV's drawing


class FloorTexture:
    """A BGR image of the floor (+y up, like a map) and the affine from its pixels to the world."""

    def __init__(self, world: FpvWorld) -> None:
        """Paint floor, grid, tape, floor markers and landmarks at `world.px_per_m`."""
        self.world = world
        b, ppm, margin = world.bounds, world.px_per_m, world.margin_m
        self.x0, self.y1 = b.x_min - margin, b.y_max + margin
        width = math.ceil((b.x_max - b.x_min + 2 * margin) * ppm)
        height = math.ceil((b.y_max - b.y_min + 2 * margin) * ppm)
        # Texture pixel (u, v) has its centre at world (x0 + (u + ½)/ppm, y1 - (v + ½)/ppm).
        self.to_world = np.array(
            [[1 / ppm, 0.0, self.x0 + 0.5 / ppm], [0.0, -1 / ppm, self.y1 - 0.5 / ppm], [0, 0, 1]]
        )
        self.outside_colour = tuple(int(v) for v in 150 * OUTSIDE_TINT)
        self.image = self._paint(width, height)

    def pixel(self, x: float, y: float) -> tuple[float, float]:
        """The texture pixel (u, v) of a world floor point."""
        ppm = self.world.px_per_m
        return (x - self.x0) * ppm - 0.5, (self.y1 - y) * ppm - 0.5

    def _paint(self, width: int, height: int) -> np.ndarray:
        world = self.world
        rng = np.random.default_rng(world.seed)
        gray = cv2.resize(floor_texture(rng), (width, height), interpolation=cv2.INTER_LINEAR)
        gray = gray.astype(np.float32)[..., None]
        inside = np.zeros((height, width), np.uint8)
        b = world.bounds
        u0, v0 = self.pixel(b.x_min, b.y_max)
        u1, v1 = self.pixel(b.x_max, b.y_min)
        box = np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]])
        self._fill(inside, box, 1)
        tint = np.where(inside[..., None] > 0, FLOOR_TINT, OUTSIDE_TINT).astype(np.float32)
        image = np.clip(gray * tint, 0, 255).astype(np.uint8)
        self._grid(image, inside)
        self._tape(image, box)
        for marker in world.floor_markers:
            self._marker(image, marker)
        for landmark in world.landmarks:
            self._landmark(image, landmark)
        return image

    def _fill(
        self,
        image: np.ndarray,
        points: np.ndarray | Sequence[Sequence[float] | np.ndarray],
        colour: int | tuple[int, ...],
    ) -> None:
        """Fill a convex polygon given in texture pixels, antialiased."""
        pts = np.round(np.asarray(points) * (1 << SHIFT)).astype(np.int32)
        cv2.fillConvexPoly(image, pts, colour, lineType=cv2.LINE_AA, shift=SHIFT)

    def _grid(self, image: np.ndarray, inside: np.ndarray) -> None:
        """Darker lines every `grid_m` through the origin, inside the bounds only."""
        world, b = self.world, self.world.bounds
        lines = np.zeros(inside.shape, np.uint8)
        half = max(1.0, 0.008 * world.px_per_m) / 2
        step = world.grid_m
        for k in range(math.ceil(b.x_min / step), math.floor(b.x_max / step) + 1):
            u = self.pixel(k * step, 0.0)[0]
            self._fill(lines, [[u - half, 0], [u + half, 0], [u + half, 1e5], [u - half, 1e5]], 1)
        for k in range(math.ceil(b.y_min / step), math.floor(b.y_max / step) + 1):
            v = self.pixel(0.0, k * step)[1]
            self._fill(lines, [[0, v - half], [1e5, v - half], [1e5, v + half], [0, v + half]], 1)
        shade = np.where((lines > 0) & (inside > 0), GRID_SHADE, 1.0).astype(np.float32)
        image[:] = np.clip(image * shade[..., None], 0, 255).astype(np.uint8)

    def _tape(self, image: np.ndarray, box: np.ndarray) -> None:
        """White tape centred on the bounds' edges."""
        half = self.world.tape_m * self.world.px_per_m / 2
        for a, b in zip(box, np.roll(box, -1, axis=0), strict=True):
            along = (b - a) / np.linalg.norm(b - a)
            side = np.array([-along[1], along[0]]) * half
            ends = along * half
            self._fill(
                image, [a - ends + side, b + ends + side, b + ends - side, a - ends - side], TAPE
            )

    def _marker(self, image: np.ndarray, marker: FloorMarker) -> None:
        """A printed marker (with its white margin) warped into place."""
        cells = get_dictionary(self.world.dictionary).markerSize + 2
        px = max(2, round(marker.size_m * self.world.px_per_m / cells))
        tile = cv2.cvtColor(
            marker_tile(self.world.dictionary, marker.marker_id, px), cv2.COLOR_GRAY2BGR
        )
        n = tile.shape[0]
        side = marker.size_m * n / (cells * px)
        k = side / n
        c, s = math.cos(marker.yaw), math.sin(marker.yaw)
        # tile pixel -> marker-local metres (+y up) -> world -> texture pixel.
        tile_to_local = np.array([[k, 0, k / 2 - side / 2], [0, -k, side / 2 - k / 2], [0, 0, 1]])
        local_to_world = np.array([[c, -s, marker.x], [s, c, marker.y], [0, 0, 1]])
        affine = np.linalg.inv(self.to_world) @ local_to_world @ tile_to_local
        cv2.warpAffine(tile, affine[:2], image.shape[1::-1], dst=image,
                       flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_TRANSPARENT)  # fmt: skip

    def _landmark(self, image: np.ndarray, landmark: Landmark) -> None:
        """A disc or a cross in its colour, from the landmark's own outline."""
        for polygon in landmark.outlines():
            pixels = np.array([self.pixel(x, y) for x, y in polygon])
            self._fill(image, pixels, landmark.colour)
