"""Goal paths as polylines: arc length, projection, lookahead points and legs split at corners."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

Point = tuple[float, float]

# Where the direction turns by more than this, a path is cut into legs: the robot stops at the
# vertex and turns in place instead of cutting the corner.
SHARP_TURN_RAD = math.radians(50.0)


@dataclass(frozen=True)
class Polyline:
    """A path of at least two distinct points with its cumulative arc length."""

    points: tuple[Point, ...]
    lengths: tuple[float, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        """Compute the cumulative lengths; refuse fewer than two distinct points."""
        if len(self.points) < 2:
            raise ValueError("a polyline needs at least two distinct points")
        lengths = [0.0]
        for (x0, y0), (x1, y1) in zip(self.points, self.points[1:], strict=False):
            lengths.append(lengths[-1] + math.hypot(x1 - x0, y1 - y0))
        if lengths[-1] <= 0.0:
            raise ValueError("a polyline needs at least two distinct points")
        object.__setattr__(self, "lengths", tuple(lengths))

    @property
    def length(self) -> float:
        """Total arc length (m)."""
        return self.lengths[-1]

    @property
    def end(self) -> Point:
        """The last point."""
        return self.points[-1]

    def point_at(self, s: float) -> Point:
        """The point at arc length s; beyond either end the end segment is extended straight."""
        i = self._segment_index(s)
        (x0, y0), (x1, y1) = self.points[i], self.points[i + 1]
        span = self.lengths[i + 1] - self.lengths[i]
        f = (s - self.lengths[i]) / span if span > 0 else 0.0
        return x0 + f * (x1 - x0), y0 + f * (y1 - y0)

    def heading_at(self, s: float) -> float:
        """Direction of travel (rad) of the segment at arc length s."""
        i = self._segment_index(s)
        (x0, y0), (x1, y1) = self.points[i], self.points[i + 1]
        return math.atan2(y1 - y0, x1 - x0)

    def _segment_index(self, s: float) -> int:
        """Index of the segment holding arc length s (clamped; zero-length segments skipped)."""
        lo, hi = 0, len(self.points) - 2
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if self.lengths[mid] <= s:
                lo = mid
            else:
                hi = mid - 1
        while lo > 0 and self.lengths[lo + 1] - self.lengths[lo] <= 0.0:
            lo -= 1
        while lo < len(self.points) - 2 and self.lengths[lo + 1] - self.lengths[lo] <= 0.0:
            lo += 1
        return lo

    def project(self, x: float, y: float, s_min: float = 0.0, s_max: float = math.inf) -> float:
        """Arc length of the point of the path within [s_min, s_max] nearest to (x, y)."""
        best_s, best_d = s_min, math.inf
        for i in range(len(self.points) - 1):
            a, b = self.lengths[i], self.lengths[i + 1]
            if b < s_min or a > s_max or b <= a:
                continue
            (x0, y0), (x1, y1) = self.points[i], self.points[i + 1]
            f = ((x - x0) * (x1 - x0) + (y - y0) * (y1 - y0)) / (b - a) ** 2
            s = min(max(a + f * (b - a), s_min, a), s_max, b)
            px, py = self.point_at(s)
            d = math.hypot(x - px, y - py)
            if d < best_d:
                best_s, best_d = s, d
        return best_s

    def distance(self, x: float, y: float) -> float:
        """Distance from (x, y) to the nearest point of the path (the cross-track error)."""
        px, py = self.point_at(self.project(x, y))
        return math.hypot(x - px, y - py)

    def lookahead(self, x: float, y: float, s: float, distance: float) -> tuple[Point, float]:
        """The first point beyond arc length s at `distance` from (x, y), and its arc length.

        Past the end the last segment is extended, so a robot near the end still aims straight.
        """
        step = min(0.005, distance / 4)
        t = s
        while t < self.length + distance:
            px, py = self.point_at(t)
            if math.hypot(px - x, py - y) >= distance:
                return (px, py), t
            t += step
        t = self.length + distance
        return self.point_at(t), t


def polyline(points: Iterable[Sequence[float]]) -> Polyline:
    """A Polyline from [x, y] pairs, dropping consecutive duplicates."""
    kept: list[Point] = []
    for p in points:
        point = (float(p[0]), float(p[1]))
        if not kept or point != kept[-1]:
            kept.append(point)
    return Polyline(tuple(kept))


def split_legs(points: Sequence[Point], sharp_rad: float = SHARP_TURN_RAD) -> list[Polyline]:
    """Cut a path at every vertex where it turns by more than `sharp_rad` (the robot stops and
    turns in place there); each leg is followed smoothly."""
    path = polyline(points)
    pts = path.points
    legs: list[Polyline] = []
    start = 0
    for i in range(1, len(pts) - 1):
        h_in = math.atan2(pts[i][1] - pts[i - 1][1], pts[i][0] - pts[i - 1][0])
        h_out = math.atan2(pts[i + 1][1] - pts[i][1], pts[i + 1][0] - pts[i][0])
        if abs(math.remainder(h_out - h_in, 2 * math.pi)) > sharp_rad:
            legs.append(Polyline(pts[start : i + 1]))
            start = i
    legs.append(Polyline(pts[start:]))
    return legs
