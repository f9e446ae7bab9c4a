"""Drawing plans, pure: strokes clipped to the paper, shared out between robots, ordered into
pen-down strokes and pen-up travel."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from arena.model.paths import Point

Stroke = tuple[Point, ...]


@dataclass(frozen=True)
class Paper:
    """The drawable rectangle in world metres."""

    x0: float
    y0: float
    x1: float
    y1: float

    def inside(self, p: Point) -> bool:
        """Whether p lies on the paper (edges included)."""
        return self.x0 <= p[0] <= self.x1 and self.y0 <= p[1] <= self.y1


@dataclass(frozen=True)
class Job:
    """One piece of a robot's plan: a path driven with the pen down (a stroke) or up (travel)."""

    points: Stroke
    pen_down: bool
    stroke: int | None = None  # index of the stroke drawn, for progress


def clip(strokes: Sequence[Sequence[Point]], paper: Paper) -> tuple[list[Stroke], int]:
    """Strokes cut to the paper (a stroke that leaves it becomes several), and how many points
    were outside. Segments crossing an edge are cut at the edge."""
    out: list[Stroke] = []
    for stroke in strokes:
        out += _clip_stroke(stroke, paper)
    outside = sum(not paper.inside(p) for stroke in strokes for p in stroke)
    return [s for s in out if _length(s) > 1e-4], outside


def _clip_stroke(stroke: Sequence[Point], paper: Paper) -> list[Stroke]:
    """The pieces of one stroke that lie on the paper."""
    out: list[Stroke] = []
    current: list[Point] = [stroke[0]] if stroke and paper.inside(stroke[0]) else []
    for i in range(1, len(stroke)):
        p = stroke[i]
        piece = _clip_segment(stroke[i - 1], p, paper)
        if piece is None or (current and current[-1] != piece[0]):
            if len(current) >= 2:
                out.append(tuple(current))
            current = []
        if piece is None:
            continue
        a, b = piece
        if not current:
            current = [a]
        current.append(b)
        if b != p:  # left the paper
            out.append(tuple(current))
            current = []
    if len(current) >= 2:
        out.append(tuple(current))
    return out


def _clip_segment(a: Point, b: Point, paper: Paper) -> tuple[Point, Point] | None:
    """Liang-Barsky: the part of segment a-b on the paper, or None."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    t0, t1 = 0.0, 1.0
    for p, q in (
        (-dx, a[0] - paper.x0),
        (dx, paper.x1 - a[0]),
        (-dy, a[1] - paper.y0),
        (dy, paper.y1 - a[1]),
    ):
        if p == 0:
            if q < 0:
                return None
            continue
        r = q / p
        if p < 0:
            t0 = max(t0, r)
        else:
            t1 = min(t1, r)
        if t0 > t1:
            return None
    start = a if t0 == 0.0 else (a[0] + t0 * dx, a[1] + t0 * dy)
    end = b if t1 == 1.0 else (a[0] + t1 * dx, a[1] + t1 * dy)
    return start, end


def _length(stroke: Sequence[Point]) -> float:
    """Arc length of a stroke."""
    return sum(math.dist(a, b) for a, b in itertools.pairwise(stroke))


def share(strokes: Sequence[Stroke], starts: Sequence[Point]) -> list[list[int]]:
    """Stroke indices per robot: the strokes sorted by the x of their middle and cut into
    contiguous bands of about equal length, the leftmost band to the robot starting leftmost.
    Bands keep robots apart while they draw."""
    if not starts:
        raise ValueError("at least one robot")
    order = sorted(range(len(strokes)), key=lambda i: _centre(strokes[i])[0])
    total = sum(_length(s) for s in strokes)
    bands: list[list[int]] = [[] for _ in starts]
    done = 0.0
    for i in order:
        length = _length(strokes[i])
        band = min(len(starts) - 1, int((done + length / 2) / total * len(starts))) if total else 0
        bands[band].append(i)
        done += length
    robots = sorted(range(len(starts)), key=lambda r: starts[r][0])
    shared: list[list[int]] = [[] for _ in starts]
    for members, robot in zip(bands, robots, strict=True):
        shared[robot] = members
    return shared


def _centre(stroke: Stroke) -> Point:
    """Mean of a stroke's points."""
    return sum(p[0] for p in stroke) / len(stroke), sum(p[1] for p in stroke) / len(stroke)


def plan_jobs(strokes: Sequence[Stroke], indices: Sequence[int], start: Point) -> list[Job]:
    """A robot's jobs: from `start`, repeatedly travel pen up to the nearest end of a stroke not yet
    drawn and draw it (reversed when its last point is nearer)."""
    jobs: list[Job] = []
    here = start
    left = list(indices)
    while left:
        best = min(
            left, key=lambda i: min(math.dist(here, strokes[i][0]), math.dist(here, strokes[i][-1]))
        )
        left.remove(best)
        stroke = strokes[best]
        if math.dist(here, stroke[-1]) < math.dist(here, stroke[0]):
            stroke = stroke[::-1]
        if math.dist(here, stroke[0]) > 0.005:
            jobs.append(Job((here, stroke[0]), pen_down=False))
        jobs.append(Job(stroke, pen_down=True, stroke=best))
        here = stroke[-1]
    return jobs


def clearance(path: Sequence[Point], others: Sequence[Sequence[Point]]) -> float:
    """Smallest distance between the polyline `path` and any of `others` (polylines; a single
    point stands for a robot standing still). Infinite when there are no others."""
    if not others or not path:
        return math.inf
    a = _samples(path)
    best = math.inf
    for other in others:
        pts = np.asarray(other, dtype=float).reshape(-1, 2)
        starts, ends = (pts[:-1], pts[1:]) if len(pts) > 1 else (pts, pts)
        seg = ends - starts
        length2 = np.maximum((seg**2).sum(axis=1), 1e-12)
        rel = a[:, None, :] - starts[None, :, :]
        f = np.clip((rel * seg[None, :, :]).sum(axis=2) / length2[None, :], 0.0, 1.0)
        nearest = starts[None, :, :] + f[:, :, None] * seg[None, :, :]
        best = min(best, float(np.sqrt(((a[:, None, :] - nearest) ** 2).sum(axis=2)).min()))
    return best


def _samples(path: Sequence[Point], spacing_m: float = 0.01) -> np.ndarray:
    """Points along a polyline at most `spacing_m` apart (its vertices included)."""
    pts = np.asarray(path, dtype=float).reshape(-1, 2)
    out = [pts[:1]]
    for p, q in itertools.pairwise(pts):
        n = max(1, math.ceil(float(np.hypot(*(q - p))) / spacing_m))
        out.append(p + (q - p) * (np.arange(1, n + 1)[:, None] / n))
    return np.concatenate(out)


@dataclass(frozen=True)
class Reservation:
    """The floor one robot claims: where it stands and the path it is driving (empty while it
    waits), and its place in the priority order."""

    rank: int
    position: Point | None
    path: Stroke = ()

    @property
    def waiting(self) -> bool:
        """Whether the robot stands still waiting for its next job."""
        return not self.path

    def points(self) -> list[Point]:
        """Its position and path as one polyline."""
        return ([self.position] if self.position is not None else []) + list(self.path)


def may_start(
    path: Sequence[Point], me: Reservation, others: Sequence[Reservation], keep_m: float
) -> bool:
    """Whether a robot may start driving `path`: it keeps `keep_m` from every other robot's
    reservation. A waiting robot ranked after `me` is not waited for (the barrier certificate
    keeps the two apart), so two robots never wait for each other."""
    claims = [
        o.points()
        for o in others
        if o.rank != me.rank and not (o.waiting and o.rank > me.rank) and o.points()
    ]
    return clearance(path, claims) >= keep_m
