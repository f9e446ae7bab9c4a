"""The overhead camera rendered live from simulated robots' true poses, fast enough for 1080p.

The floor is rendered, distorted and lit once. Each frame copies it and redraws only the image
regions around the robots (each robot drawn with motion blur at 2x, box-filtered, distorted and
lit as the full renderer does, through fixed-point lens maps and light gains: within a grey level
or two of it, about twice as fast), then adds sensor noise from a few precomputed fields and
compresses the frame as a grayscale JPEG. Robots are anything with the `ScriptedRobot` geometry
attributes and a `pose(t)` method (here: `LiveRobot`, which reads a `SimRobot`).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import cv2
import numpy as np

from arena.model.kinematics import body_speeds, move
from arena.model.types import Pose2D
from arena.sim.overhead.scene import SceneRenderer, SceneSpec
from arena.sim.render import bounding_box

NOISE_FIELDS = 6
TRUTH_FRAMES = 600
MAP_STEP = 8  # the coarse map used to find which output pixels a canvas region reaches
BLUR_STEPS = 4  # sub-exposures at most: each is a marker warp, the frame's main cost
LIGHT_ONE = 128  # the light field's gain 1.0 in the fixed-point gain image
# Half the side of the square around a robot's centre that holds its box at any yaw, in body
# lengths (1/sqrt(2) and a margin).
BOX_REACH = 0.75


State = tuple[float, Pose2D, tuple[float, float]]  # a physics tick: its time, pose, (v, w)


@dataclass(frozen=True)
class LiveRobot:
    """A robot of the overhead scene whose pose comes from `state()`: its latest physics ticks,
    oldest first, each (t, pose, (v, w)).

    Between two physics ticks the pose is carried forward along the arc of the body speeds, so
    every sub-exposure of the motion blur sees a distinct pose, as a real shutter would.
    """

    name: str
    marker_id: int
    state: Callable[[], Sequence[State]]
    marker_size_m: float = 0.11
    marker_height_m: float = 0.10
    body_m: float = 0.15
    wheel_radius_m: float = 0.0275
    wheel_distance_m: float = 0.114

    def pose(self, t: float) -> Pose2D:
        """The pose at monotonic time t: from the latest physics tick at or before t, carried
        along its arc (within 0.2 s of it). A frame is rendered a little after its capture
        time; a tick between the two, where the wheels may have reversed, must not be carried
        back to it with its new speeds."""
        ticks = self.state()
        t0, pose, (v, w) = next((tick for tick in reversed(ticks) if tick[0] <= t), ticks[0])
        return move(pose, v, w, max(-0.2, min(0.2, t - t0)))


def sim_robot_state(robot: Any) -> Callable[[], tuple[State, ...]]:
    """`LiveRobot.state` for a `arena_robot_clients.sim.SimRobot` (its latest ticks' times,
    poses and body speeds)."""
    model = robot.model

    def state() -> tuple[State, ...]:
        return tuple(
            (t, pose, body_speeds(left, right, model.wheel_radius_m, model.wheel_distance_m))
            for t, pose, (left, right) in robot.ticks
        )

    return state


class LiveOverhead(SceneRenderer):
    """`render(t)` as SceneRenderer's, redrawing only the robots' regions; `jpeg()` for now."""

    def __init__(self, spec: SceneSpec, clock: Callable[[], float] = time.monotonic) -> None:
        """Render the static floor through the lens once and prepare the noise fields."""
        super().__init__(spec)
        self._clock = clock
        self._small = cv2.resize(self._floor, self.canvas.size1, interpolation=cv2.INTER_AREA)
        # Fixed-point lens maps (1/32 px) remap about twice as fast as the float ones.
        self._map1, self._map2 = cv2.convertMaps(self.canvas.map_x, self.canvas.map_y, cv2.CV_16SC2)
        # The light as a gain in 1/128ths: one integer multiply per pixel, rounded.
        self._gain = np.clip(np.round(self._light * LIGHT_ONE), 0, 255).astype(np.uint8)
        self._static = self._lit(
            self._remap(self._small, 0, 0, spec.width, spec.height), self._gain
        )
        rng = np.random.default_rng(spec.seed + 1)
        shape = (spec.height, spec.width)
        fields = [rng.normal(0.0, spec.noise_sigma, shape) for _ in range(NOISE_FIELDS)]
        self._noise_up = [np.clip(f, 0, 255).astype(np.uint8) for f in fields]
        self._noise_down = [np.clip(-f, 0, 255).astype(np.uint8) for f in fields]
        self._coarse_x = self.canvas.map_x[::MAP_STEP, ::MAP_STEP]
        self._coarse_y = self.canvas.map_y[::MAP_STEP, ::MAP_STEP]
        # How far the lens moves any pixel from where the 1x canvas has it (output px): bounds
        # the part of the coarse map that can reach a canvas box.
        grid_y, grid_x = np.mgrid[0 : spec.height : MAP_STEP, 0 : spec.width : MAP_STEP]
        self._shift = (
            float(np.median(grid_x - self._coarse_x)),
            float(np.median(grid_y - self._coarse_y)),
        )
        self._reach = (
            int(
                np.ceil(
                    max(
                        np.abs(grid_x - self._coarse_x - self._shift[0]).max(),
                        np.abs(grid_y - self._coarse_y - self._shift[1]).max(),
                    )
                )
            )
            + 2 * MAP_STEP
        )
        self._work = self._floor.copy()  # the 2x canvas, robots drawn and then erased
        self._work_small = self._small.copy()
        self._frames = 0
        # (mid-exposure time, true pose of every robot) of the latest frames, for checking.
        self.frame_s: deque[float] = deque(maxlen=TRUTH_FRAMES)  # render + encode, each frame
        self.truth: deque[tuple[float, dict[str, Pose2D]]] = deque(maxlen=TRUTH_FRAMES)

    @staticmethod
    def _lit(image: np.ndarray, gain: np.ndarray) -> np.ndarray:
        """Apply the light field (gain in 1/128ths) to a distorted 1x region."""
        return cv2.multiply(image, gain, scale=1.0 / LIGHT_ONE)

    def _remap(self, small: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
        """Output pixels x0..x1, y0..y1 through the lens from the 1x canvas."""
        return cv2.remap(
            small,
            self._map1[y0:y1, x0:x1],
            self._map2[y0:y1, x0:x1],
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )

    def _output_box(self, box2: tuple[int, ...]) -> tuple[int, int, int, int] | None:
        """Output pixels whose lens map lands in the 2x canvas box (plus a margin), or None."""
        x0, y0, x1, y1 = (v / 2 for v in box2)
        # Only the coarse cells the lens can bring there are looked at.
        rows, cols = self._coarse_x.shape
        reach, (sx, sy) = self._reach, self._shift
        c0 = max(0, int((x0 + sx - reach) // MAP_STEP))
        c1 = min(cols, int((x1 + sx + reach) // MAP_STEP) + 1)
        r0 = max(0, int((y0 + sy - reach) // MAP_STEP))
        r1 = min(rows, int((y1 + sy + reach) // MAP_STEP) + 1)
        cx, cy = self._coarse_x[r0:r1, c0:c1], self._coarse_y[r0:r1, c0:c1]
        inside = (cx >= x0 - 2) & (cx <= x1 + 2) & (cy >= y0 - 2) & (cy <= y1 + 2)
        hit_rows = np.flatnonzero(inside.any(axis=1))
        hit_cols = np.flatnonzero(inside.any(axis=0))
        if hit_rows.size == 0:
            return None
        h, w = self.spec.height, self.spec.width
        return (
            max(0, (c0 + int(hit_cols[0]) - 1) * MAP_STEP),
            max(0, (r0 + int(hit_rows[0]) - 1) * MAP_STEP),
            min(w, (c0 + int(hit_cols[-1]) + 2) * MAP_STEP),
            min(h, (r0 + int(hit_rows[-1]) + 2) * MAP_STEP),
        )

    def render_gray(self, t: float) -> np.ndarray:
        """The 1080p grayscale frame at time t (mid-exposure), before JPEG compression."""
        out = self._static.copy()
        self.truth.append((t, {r.name: r.pose(t) for r in self.spec.robots}))
        boxes = []
        for robot in self.spec.robots:
            box = self._draw_blurred(robot, t)
            if box is not None:
                x0, y0, x1, y1 = box
                # Even 2x pixels, so the box filter matches the full-canvas resize.
                boxes.append((x0 - x0 % 2, y0 - y0 % 2, x1 + x1 % 2, y1 + y1 % 2))
        for x0, y0, x1, y1 in boxes:
            down = cv2.resize(
                self._work[y0:y1, x0:x1],
                ((x1 - x0) // 2, (y1 - y0) // 2),
                interpolation=cv2.INTER_AREA,
            )
            self._work_small[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2] = down
        for box2 in boxes:
            roi = self._output_box(box2)
            if roi is None:
                continue
            ox0, oy0, ox1, oy1 = roi
            warped = self._remap(self._work_small, ox0, oy0, ox1, oy1)
            out[oy0:oy1, ox0:ox1] = self._lit(warped, self._gain[oy0:oy1, ox0:ox1])
        for x0, y0, x1, y1 in boxes:  # back to the bare floor for the next frame
            self._work[y0:y1, x0:x1] = self._floor[y0:y1, x0:x1]
            sl = np.s_[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2]
            self._work_small[sl] = self._small[sl]
        k = self._frames % NOISE_FIELDS
        self._frames += 1
        cv2.add(out, self._noise_up[k], dst=out)
        cv2.subtract(out, self._noise_down[k], dst=out)
        return out

    def _draw_blurred(self, robot: Any, t: float) -> tuple[int, ...] | None:
        """Draw the robot motion-blurred into the 2x work canvas; its box, or None off-view."""
        steps = min(BLUR_STEPS, self._blur_steps(robot, t))
        exposure = self.spec.exposure_s
        times = t + exposure * (np.arange(steps) + 0.5 - steps / 2) / steps
        poses = [robot.pose(float(ti)) for ti in times]
        r = robot.body_m * BOX_REACH
        pts = [
            [p.x + dx * r, p.y + dy * r, z]
            for p in poses
            for z in (0.0, robot.marker_height_m)
            for dx, dy in ((-1, -1), (1, 1), (-1, 1), (1, -1))
        ]
        box = bounding_box(self.canvas.project(np.array(pts)), self._work.shape)
        if box is None:
            return None
        x0, y0, x1, y1 = box
        region = self._work[y0:y1, x0:x1]
        if steps == 1:
            self._draw_robot(region, (x0, y0), robot, poses[0])
            return box
        floor = region.copy()
        tile = np.empty_like(floor)
        acc = np.zeros(floor.shape, np.uint16)
        for p in poses:
            np.copyto(tile, floor)
            self._draw_robot(tile, (x0, y0), robot, p)
            np.add(acc, tile, out=acc)
        region[...] = cv2.convertScaleAbs(acc, alpha=1.0 / steps)  # the mean, rounded
        return box

    def jpeg(self, t: float | None = None) -> bytes:
        """One JPEG of the scene at capture time t (mid-exposure; default: half an exposure ago),
        what the camera's producer calls."""
        start = time.perf_counter()
        image = self.render_gray(self._clock() - self.spec.exposure_s / 2 if t is None else t)
        ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.spec.jpeg_quality])
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        self.frame_s.append(time.perf_counter() - start)
        return data.tobytes()


def live_spec(base: SceneSpec, robots: Sequence[LiveRobot]) -> SceneSpec:
    """`base` with the live robots on its floor."""
    return replace(base, robots=tuple(robots))  # type: ignore[arg-type]
