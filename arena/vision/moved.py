"""Noticing that a camera moved after its world frame was locked (a phone bumped, a tripod turned).

The locked extrinsics put every floor marker that placed the camera at known pixels. When every
one of them the camera still sees is off those pixels, frame after frame, the camera moved (a
marker moved alone leaves the others where they were: that one is left out at the next lock,
arena.vision.floor_map). The processor then locks its world frame again, from the frame's and the
mapped markers it sees now, as a refresh would.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import cv2
import numpy as np

from arena.vision.camera_model import CameraModel
from arena.vision.detect import Detection
from arena.vision.world import WorldFrame

MOVED_PX = 3.0  # a marker this far off (its median corner, pixels) is not where it was
MOVED_FRAMES = 10  # frames in a row with every known marker in view off: the camera moved


class MoveWatch:
    """Counts the frames in a row in which every known floor marker seen is off its place."""

    def __init__(self, frames: int = MOVED_FRAMES, threshold_px: float = MOVED_PX) -> None:
        """`frames` such frames in a row make a move."""
        self.frames = max(1, frames)
        self.threshold_px = threshold_px
        self.off = 0  # frames in a row with every known marker seen off
        self._placed: tuple[WorldFrame, CameraModel, dict[int, np.ndarray]] | None = None

    def step(
        self,
        world: WorldFrame,
        layout: Mapping[int, np.ndarray],
        detections: Iterable[Detection],
        model: CameraModel,
    ) -> bool:
        """One located frame: whether the camera has now moved. `layout`: the world corners of
        every known floor marker (those `world` was placed by are compared)."""
        expected = self._expected(world, layout, model)
        # A marker's median corner distance: a camera that moved moves all four corners, a
        # corner that a passing robot shades or blurs does not count.
        errors = [
            float(np.median(np.linalg.norm(d.corners - expected[d.marker_id], axis=1)))
            for d in detections
            if d.marker_id in expected
        ]
        if not errors:
            return False  # nothing to compare: a frame with every marker covered counts neither way
        self.off = self.off + 1 if min(errors) > self.threshold_px else 0
        return self.off >= self.frames

    def _expected(
        self, world: WorldFrame, layout: Mapping[int, np.ndarray], model: CameraModel
    ) -> dict[int, np.ndarray]:
        """Where the locked extrinsics put each marker's corners in the image (cached per lock)."""
        placed = self._placed
        if placed is not None and placed[0] is world and placed[1] is model:
            return placed[2]
        self.off = 0
        rvec, tvec = world.world_to_camera.rvec_tvec()
        expected = {}
        for marker_id in world.markers:
            corners = layout.get(marker_id)
            if corners is not None:
                pixels, _ = cv2.projectPoints(
                    np.asarray(corners, np.float64), rvec, tvec, model.matrix, model.dist
                )
                expected[marker_id] = pixels.reshape(-1, 2)
        self._placed = (world, model, expected)
        return expected
