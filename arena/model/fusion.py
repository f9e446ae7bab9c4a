"""Several cameras' measurements of one robot as one pose, each weighted by its expected error.

Each camera's pose of a marker comes with the standard deviations it is expected to have (see
`expected_error`): large where a camera sees the marker small, and growing without bound as the
marker nears the edge of its image. A robot crossing from one camera's view into another's is
then handed over continuously: the camera it leaves counts for less and less before it loses
the marker, so the fused pose never jumps by the (sub-millimetre) difference between the two
cameras' extrinsics.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from arena.model.types import Pose2D, wrap_angle

# The corner noise of a well-lit marker after sub-pixel refinement, in pixels (one sigma).
CORNER_SIGMA_PX = 0.1
# The taper towards the image edge starts this many marker sides inside the image.
EDGE_TAPER_SIDES = 1.0
# The smallest taper weight: a marker touching the border still counts, a hundredth as much.
_MIN_TAPER = 0.01


@dataclass(frozen=True, slots=True)
class Measurement:
    """One camera's pose of a robot with its expected standard deviations (metres, radians)."""

    pose: Pose2D
    sigma_xy: float
    sigma_yaw: float


def edge_taper(border_px: float, side_px: float) -> float:
    """1 well inside the image, falling smoothly (smoothstep) to a small floor at its edge.

    `border_px` is the distance of the marker's nearest corner to the image border, `side_px`
    the marker's side in pixels.
    """
    ramp = EDGE_TAPER_SIDES * max(side_px, 1.0)
    u = min(max(border_px / ramp, 0.0), 1.0)
    return max(u * u * (3.0 - 2.0 * u), _MIN_TAPER)


def expected_error(
    marker_size_m: float, side_px: float, border_px: float, corner_sigma_px: float = CORNER_SIGMA_PX
) -> tuple[float, float]:
    """(sigma_xy, sigma_yaw) of a ray-plane pose from a marker `side_px` pixels wide.

    The centre is the mean of four corners (corner noise / 2, in metres at the marker's scale);
    the yaw is the direction of sides `side_px` long (corner noise * sqrt(2) / side, averaged
    over four sides). Both are divided by the square root of the edge taper, so that their
    weights (inverse variances) fall with it.
    """
    side_px = max(side_px, 1.0)
    metres_per_px = marker_size_m / side_px
    taper = math.sqrt(edge_taper(border_px, side_px))
    sigma_xy = corner_sigma_px * metres_per_px / 2.0 / taper
    sigma_yaw = corner_sigma_px * math.sqrt(2.0) / side_px / 2.0 / taper
    return sigma_xy, sigma_yaw


def advance(pose: Pose2D, v: float, w: float, dt: float) -> Pose2D:
    """`pose` carried dt seconds along a unicycle arc (v m/s forward, w rad/s)."""
    if dt == 0.0:
        return pose
    mid = pose.yaw + 0.5 * w * dt
    return Pose2D(
        pose.x + v * dt * math.cos(mid),
        pose.y + v * dt * math.sin(mid),
        wrap_angle(pose.yaw + w * dt),
    )


def fuse(measurements: Sequence[Measurement]) -> Measurement:
    """The inverse-variance weighted mean of measurements of one pose at one instant.

    Yaw is averaged on the circle (the weighted mean of unit vectors), so that -179° and 179°
    average to 180°, not 0°.
    """
    if not measurements:
        raise ValueError("nothing to fuse")
    if len(measurements) == 1:
        return measurements[0]
    wxy = [1.0 / m.sigma_xy**2 for m in measurements]
    wyaw = [1.0 / m.sigma_yaw**2 for m in measurements]
    total_xy, total_yaw = sum(wxy), sum(wyaw)
    x = sum(w * m.pose.x for w, m in zip(wxy, measurements, strict=True)) / total_xy
    y = sum(w * m.pose.y for w, m in zip(wxy, measurements, strict=True)) / total_xy
    # Around the first yaw, so that the mean of nearly equal angles stays exact.
    ref = measurements[0].pose.yaw
    c = sum(w * math.cos(m.pose.yaw - ref) for w, m in zip(wyaw, measurements, strict=True))
    s = sum(w * math.sin(m.pose.yaw - ref) for w, m in zip(wyaw, measurements, strict=True))
    yaw = wrap_angle(ref + math.atan2(s, c))
    return Measurement(Pose2D(x, y, yaw), 1.0 / math.sqrt(total_xy), 1.0 / math.sqrt(total_yaw))
