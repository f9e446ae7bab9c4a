"""The seeds' localization method, in-process (bench.localization) and as a whole process.

    python -m bench.seed_method FRAMES_DIR --config arena.toml --out poses.jsonl

What the seeds did for every frame: a full colour decode, OpenCV's ArUco detector with its
default parameters on the whole frame, one IPPE_SQUARE solvePnP per marker, each robot's pose
expressed in the origin marker's frame (taken from the first frame that shows it, the seed's 'r'
key). As a command it reads only what the seeds read (the arena's marker ids and sizes, the
calibration) and imports only OpenCV and NumPy, so its start-up is the seeds' too: the baseline
that `bench.offline` times `arena track` against as whole processes.
"""

from __future__ import annotations

import argparse
import json
import math
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

if TYPE_CHECKING:
    from arena.config import ArenaConfig
    from arena.vision.camera_model import CameraModel

Estimates = dict[tuple[int, str], tuple[float, float, float]]


@dataclass(frozen=True)
class SeedArena:
    """What the seeds knew of an arena: dictionary, origin marker, robot markers, intrinsics."""

    dictionary: str
    origin_id: int
    origin_size_m: float
    robots: dict[int, tuple[str, float]]  # marker id -> (robot name, marker side in metres)
    matrix: np.ndarray
    dist: np.ndarray

    @classmethod
    def from_config(cls, config: ArenaConfig, model: CameraModel) -> SeedArena:
        """From a loaded arena.toml and camera model."""
        return cls(
            config.dictionary,
            config.world.origin_marker,
            config.world.origin_marker_size_m,
            {r.marker_id: (r.name, r.marker_size_m) for r in config.robots},
            model.matrix,
            model.dist,
        )

    @classmethod
    def read(cls, path: Path) -> SeedArena:
        """From arena.toml's `[markers]`, `[world]`, `[[robots]]` and the first camera's
        calibration YAML (Arena's own format, as OpenCV's FileStorage writes it)."""
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        world = data["world"]
        storage = cv2.FileStorage(
            str(path.parent / data["cameras"][0]["calibration"]), cv2.FILE_STORAGE_READ
        )
        matrix = storage.getNode("camera_matrix").mat()
        dist = storage.getNode("distortion_coefficients").mat().reshape(-1)
        storage.release()
        robots = {
            int(r["marker_id"]): (r["name"], float(r["marker_size_m"])) for r in data["robots"]
        }
        return cls(
            data["markers"]["dictionary"],
            int(world["origin_marker"]),
            float(world["origin_marker_size_m"]),
            robots,
            matrix,
            dist,
        )


def _object_points(size: float) -> np.ndarray:
    """A square marker's corners (TL, TR, BR, BL) in its own frame, as IPPE_SQUARE wants them."""
    h = size / 2.0
    return np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], np.float64)


def _dictionary(name: str) -> cv2.aruco.Dictionary:
    """One of OpenCV's predefined dictionaries by its name (DICT_4X4_1000, ...)."""
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


class SeedMethod:
    """The seeds' method: full colour decode, default detector, one PnP per marker."""

    def __init__(self, arena: SeedArena) -> None:
        """Default detector parameters, as the seeds used them."""
        self.detector = cv2.aruco.ArucoDetector(
            _dictionary(arena.dictionary), cv2.aruco.DetectorParameters()
        )
        self.arena = arena
        self.origin_to_camera: tuple[np.ndarray, np.ndarray] | None = None  # (R, t)
        self.estimates: Estimates = {}
        self.seconds = 0.0

    def step(self, n: int, path: Path) -> dict[str, tuple[float, float, float]]:
        """Read, decode, detect and solve frame `n` (timed); its robots' (x, y, yaw)."""
        start = time.perf_counter()
        found = self._step(path)
        self.seconds += time.perf_counter() - start
        for robot, pose in found.items():
            self.estimates[(n, robot)] = pose
        return found

    def _step(self, path: Path) -> dict[str, tuple[float, float, float]]:
        """The seed pipeline itself."""
        arena = self.arena
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        corners, ids, _ = self.detector.detectMarkers(gray)
        if ids is None:
            return {}
        poses = {}
        for quad, marker_id in zip(corners, ids.ravel(), strict=True):
            if marker_id == arena.origin_id:
                size = arena.origin_size_m
            elif marker_id in arena.robots:
                size = arena.robots[marker_id][1]
            else:
                continue
            ok, rvec, tvec = cv2.solvePnP(
                _object_points(size),
                quad.reshape(4, 2),
                arena.matrix,
                arena.dist,
                flags=cv2.SOLVEPNP_IPPE_SQUARE,
            )
            if ok:
                poses[int(marker_id)] = (cv2.Rodrigues(rvec)[0], tvec.reshape(3))
        if self.origin_to_camera is None and arena.origin_id in poses:
            self.origin_to_camera = poses[arena.origin_id]
        if self.origin_to_camera is None:
            return {}
        rotation, translation = self.origin_to_camera
        found = {}
        for marker_id, (r, t) in poses.items():
            if marker_id in arena.robots:
                in_origin = rotation.T @ r
                position = rotation.T @ (t - translation)
                forward = in_origin[:, 1]
                found[arena.robots[marker_id][0]] = (
                    float(position[0]),
                    float(position[1]),
                    math.atan2(forward[1], forward[0]),
                )
        return found


def main() -> None:
    """Track a folder of JPEG frames the seeds' way; one JSON line per robot per frame."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("frames", type=Path, help="folder of JPEG frames")
    parser.add_argument("--config", type=Path, required=True, help="the arena's arena.toml")
    parser.add_argument("--out", type=Path, required=True, help="poses.jsonl to write")
    args = parser.parse_args()
    seed = SeedMethod(SeedArena.read(args.config))
    with args.out.open("w", encoding="utf-8") as out:
        for n, path in enumerate(sorted(args.frames.glob("*.jpg"))):
            for robot, (x, y, yaw) in seed.step(n, path).items():
                out.write(json.dumps({"frame": n, "robot": robot, "x": x, "y": y, "yaw": yaw}))
                out.write("\n")


if __name__ == "__main__":
    main()
