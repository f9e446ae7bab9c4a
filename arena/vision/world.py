"""The world frame: camera extrinsics from the floor markers, averaged over frames, then locked."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from arena.config import WorldConfig
from arena.model.geometry import RigidTransform, marker_object_points
from arena.vision.camera_model import CameraModel
from arena.vision.detect import Detection

# A frame whose floor-marker corners sit further than this from the running median is an outlier
# (a person walking over the marker, a bad detection) and is left out of the average.
_OUTLIER_PX = 1.5


@dataclass(frozen=True)
class WorldFrame:
    """Locked camera extrinsics (world -> camera) and how they were obtained."""

    world_to_camera: RigidTransform
    frames_used: int
    reprojection_px: float
    # The `camera` frame's floor rectangle the camera sees whole (x_min, y_min, x_max, y_max).
    footprint_m: tuple[float, float, float, float] | None = None

    @property
    def camera_position(self) -> np.ndarray:
        """The camera centre in world coordinates (metres)."""
        return self.world_to_camera.inverse().translation


def floor_marker_layout(world: WorldConfig) -> dict[int, np.ndarray]:
    """World coordinates (4x3: TL, TR, BR, BL) of every floor marker's corners."""
    if world.frame == "corner_markers" and world.corner_markers is not None:
        size = float(world.corner_marker_size_m or 0.0)
        width, height, half = float(world.width_m or 0.0), float(world.height_m or 0.0), size / 2
        ids = world.corner_markers
        centres = {
            ids.bottom_left: (half, half),  # its bottom-left corner is (0, 0)
            ids.bottom_right: (width - half, half),  # its bottom-right corner is (width, 0)
            ids.top_left: (half, height - half),  # its top-left corner is (0, height)
            ids.top_right: (width - half, height - half),  # its top-right is (width, height)
        }
        local = marker_object_points(size)
        return {mid: local + np.array([cx, cy, 0.0]) for mid, (cx, cy) in centres.items()}
    return {world.origin_marker: marker_object_points(world.origin_marker_size_m)}


def solve_extrinsics(
    corners: dict[int, np.ndarray], layout: dict[int, np.ndarray], model: CameraModel
) -> tuple[RigidTransform, float]:
    """One PnP over all corners of all floor markers: planar IPPE, then Levenberg–Marquardt."""
    ids = sorted(corners)
    obj = np.vstack([layout[i] for i in ids]).astype(np.float64)
    img = np.vstack([corners[i] for i in ids]).astype(np.float64)
    # IPPE_SQUARE needs the canonical square layout, which a lone marker_object_points is.
    flag = cv2.SOLVEPNP_IPPE_SQUARE if len(ids) == 1 else cv2.SOLVEPNP_IPPE
    ok, rvec, tvec = cv2.solvePnP(obj, img, model.matrix, model.dist, flags=flag)
    if not ok:
        raise ValueError("solvePnP failed on the floor markers")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, model.matrix, model.dist, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, model.matrix, model.dist)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))
    return RigidTransform.from_rvec_tvec(rvec, tvec), rms


class WorldEstimator:
    """Collects floor-marker corners over the first good frames and averages them."""

    def __init__(self, world: WorldConfig, frames_needed: int = 10) -> None:
        """`frames_needed` good frames (all floor markers seen once) make a lock."""
        self.layout = floor_marker_layout(world)
        self.frames_needed = max(1, frames_needed)
        self._samples: list[dict[int, np.ndarray]] = []

    @property
    def collected(self) -> int:
        """Good frames gathered so far."""
        return len(self._samples)

    def reset(self) -> None:
        """Forget everything gathered (the 'refresh' of the seed's 'r' key)."""
        self._samples.clear()

    def missing(self, detections: list[Detection]) -> list[int]:
        """Floor marker ids not seen exactly once among `detections`."""
        counts: dict[int, int] = {}
        for det in detections:
            counts[det.marker_id] = counts.get(det.marker_id, 0) + 1
        return [mid for mid in self.layout if counts.get(mid) != 1]

    def add(self, detections: list[Detection]) -> bool:
        """Offer one frame's careful detections; True when it was used."""
        if self.missing(detections):
            return False
        sample = {d.marker_id: d.corners for d in detections if d.marker_id in self.layout}
        self._samples.append(sample)
        return True

    @property
    def ready(self) -> bool:
        """Whether enough good frames were gathered."""
        return len(self._samples) >= self.frames_needed

    def estimate(self, model: CameraModel) -> WorldFrame:
        """Average each corner over the frames (outliers dropped), then one PnP over them all."""
        if not self._samples:
            raise ValueError("no floor-marker frames gathered")
        stacked = {mid: np.stack([s[mid] for s in self._samples]) for mid in self.layout}
        every = np.concatenate([stacked[mid] for mid in self.layout], axis=1)  # (F, 4M, 2)
        median = np.median(every, axis=0)
        deviation = np.max(np.linalg.norm(every - median, axis=2), axis=1)
        keep = deviation <= _OUTLIER_PX
        if not np.any(keep):
            keep = deviation <= np.min(deviation)
        corners = {mid: stacked[mid][keep].mean(axis=0) for mid in self.layout}
        transform, rms = solve_extrinsics(corners, self.layout, model)
        return WorldFrame(transform, int(np.count_nonzero(keep)), rms)


def missing_markers(world: WorldConfig, missing: list[int]) -> str:
    """Which floor markers the world frame still waits for ("origin marker 10")."""
    if world.frame == "corner_markers":
        return "corner markers " + ", ".join(str(m) for m in sorted(missing))
    return f"origin marker {world.origin_marker}"
