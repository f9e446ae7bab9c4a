"""The world frame: camera extrinsics from the floor markers, averaged over frames, then locked."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arena.config import WorldConfig
from arena.model.geometry import RigidTransform, marker_object_points
from arena.vision.camera_model import CameraModel
from arena.vision.detect import Detection
from arena.vision.floor_map import FloorMap, average_corners, extrinsics_from_floor, solve_pnp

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
    # The floor markers the extrinsics come from, and those seen but left out (moved).
    markers: tuple[int, ...] = ()
    outliers: tuple[int, ...] = ()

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
    transform, per_marker = solve_pnp(corners, layout, model)
    rms = float(np.sqrt(np.mean([e**2 for e in per_marker.values()])))
    return transform, rms


class WorldEstimator:
    """Collects floor-marker corners over the first good frames and averages them.

    Without a map every frame marker must be seen in a frame; with `world.map_markers`, a frame
    that sees any known floor marker (a frame marker, or a marker of `floor_map`) counts, and
    the camera is placed by all of them (a mapped one that disagrees is left out).
    """

    def __init__(
        self, world: WorldConfig, frames_needed: int = 10, floor_map: FloorMap | None = None
    ) -> None:
        """`frames_needed` good frames (all floor markers seen once) make a lock."""
        self.anchors = floor_marker_layout(world)
        self.layout = {**self.anchors, **(floor_map.layout() if floor_map else {})}
        self.any_marker = bool(world.map_markers)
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
        """Floor marker ids a frame waits for: not seen exactly once among `detections` (with a
        map, every known one when none is)."""
        counts: dict[int, int] = {}
        for det in detections:
            counts[det.marker_id] = counts.get(det.marker_id, 0) + 1
        missing = [mid for mid in self.layout if counts.get(mid) != 1]
        if self.any_marker and len(missing) < len(self.layout):
            return []
        return missing

    def add(self, detections: list[Detection]) -> bool:
        """Offer one frame's careful detections; True when it was used."""
        if self.missing(detections):
            return False
        counts: dict[int, int] = {}
        for det in detections:
            counts[det.marker_id] = counts.get(det.marker_id, 0) + 1
        sample = {
            d.marker_id: d.corners
            for d in detections
            if d.marker_id in self.layout and counts[d.marker_id] == 1
        }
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
        corners, used = average_corners(self._samples, _OUTLIER_PX)
        fix = extrinsics_from_floor(corners, self.layout, model, trusted=self.anchors)
        return WorldFrame(
            fix.world_to_camera,
            used,
            fix.reprojection_px,
            markers=fix.used,
            outliers=fix.outliers,
        )


def missing_markers(world: WorldConfig, missing: list[int]) -> str:
    """Which floor markers the world frame still waits for ("origin marker 10")."""
    mapped = sorted(set(missing) & set(world.map_markers))
    if world.frame == "corner_markers":
        frame = [m for m in sorted(missing) if m not in mapped]
        text = "corner markers " + ", ".join(str(m) for m in frame) if frame else ""
    else:
        text = f"origin marker {world.origin_marker}" if world.origin_marker in missing else ""
    if mapped:
        text = (text + " or " if text else "") + "map markers " + ", ".join(map(str, mapped))
    return text
