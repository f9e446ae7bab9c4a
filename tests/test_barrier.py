"""Robots sharing the floor: barrier certificates, reservations and stroke sharing."""

from __future__ import annotations

import math

import pytest

from arena.model.barrier import make_unicycle_barrier
from arena.model.drawing import Paper, clearance, clip, plan_jobs, share
from arena.model.pursuit import Limits, make_pure_pursuit
from arena.model.types import Pose2D
from arena.sim.motion.follow import PlanDriver, PursuitDriver, SimSettings, simulate
from arena.sim.motion.shapes import picture


def test_certificate_changes_nothing_when_robots_are_far_apart() -> None:
    barrier = make_unicycle_barrier(0.2)
    poses = [Pose2D(0.0, 0.0, 0.0), Pose2D(2.0, 0.0, math.pi)]
    safe = barrier(poses, [(0.1, 0.5), (0.1, -0.2)], None)
    assert safe == [pytest.approx((0.1, 0.5)), pytest.approx((0.1, -0.2))]


def test_certificate_slows_robots_heading_into_each_other() -> None:
    barrier = make_unicycle_barrier(0.2)
    poses = [Pose2D(0.0, 0.0, 0.0), Pose2D(0.3, 0.0, math.pi)]
    (v0, _), (v1, _) = barrier(poses, [(0.15, 0.0), (0.15, 0.0)], None)
    assert v0 < 0.15 and v1 < 0.15
    # the robot that draws (heavier weight) gives way less
    (w0, _), (w1, _) = barrier(poses, [(0.15, 0.0), (0.15, 0.0)], [10.0, 1.0])
    assert w0 > w1


def _swap(certificate) -> float:
    """Two robots drive to each other's start; the closest their centres came."""
    settings = SimSettings(max_time_s=25.0)
    limits = Limits(speed=0.15)
    starts = [Pose2D(0.2, 0.5, 0.0), Pose2D(1.2, 0.52, math.pi)]
    drivers = [
        PursuitDriver(
            make_pure_pursuit(limits), [(0.2, 0.5), (1.2, 0.5)], settings.latency, limits
        ),
        PursuitDriver(
            make_pure_pursuit(limits), [(1.2, 0.52), (0.2, 0.52)], settings.latency, limits
        ),
    ]
    closest = [math.inf]

    def watch(_t: float, poses: list[Pose2D]) -> None:
        closest[0] = min(closest[0], math.dist((poses[0].x, poses[0].y), (poses[1].x, poses[1].y)))

    simulate(drivers, starts, settings, seed=3, certificate=certificate, on_tick=watch)
    return closest[0]


def test_head_on_robots_never_come_closer_than_the_safety_distance() -> None:
    assert _swap(None) < 0.05  # without the certificate they drive through each other
    assert _swap(make_unicycle_barrier(0.2)) >= 0.2


def test_clip_cuts_strokes_at_the_paper_edge() -> None:
    paper = Paper(0.0, 0.0, 1.0, 1.0)
    strokes, outside = clip([[(0.5, 0.5), (1.5, 0.5), (1.5, 0.8), (0.5, 0.8)]], paper)
    assert outside == 2
    assert strokes == [((0.5, 0.5), (1.0, 0.5)), ((1.0, 0.8), (0.5, 0.8))]
    assert clip([[(2, 2), (3, 3)]], paper) == ([], 2)


def test_strokes_are_shared_in_bands_and_ordered_nearest_first() -> None:
    strokes = [((0.1, 0.1), (0.2, 0.1)), ((0.9, 0.1), (0.8, 0.1)), ((0.3, 0.1), (0.3, 0.2))]
    strokes.append(((0.7, 0.3), (0.7, 0.4)))
    shares = share(strokes, [(1.0, 0.0), (0.0, 0.0)])
    assert shares == [[3, 1], [0, 2]]  # the right robot gets the right strokes
    jobs = plan_jobs(strokes, [1], (1.0, 0.0))
    assert [j.pen_down for j in jobs] == [False, True]
    assert jobs[1].points == ((0.9, 0.1), (0.8, 0.1))
    reversed_jobs = plan_jobs(strokes, [1], (0.7, 0.1))
    assert reversed_jobs[1].points == ((0.8, 0.1), (0.9, 0.1))  # drawn from its nearer end
    assert clearance([(0, 0), (1, 0)], [[(0.5, 0.3)], [(2, 0), (2, 1)]]) == pytest.approx(0.3)


def test_two_robots_draw_one_picture_and_keep_the_safety_distance() -> None:
    settings = SimSettings(max_time_s=200.0)
    limits = Limits(speed=0.15)
    strokes, _ = clip(picture(), Paper(0.3, 0.3, 1.3, 1.0))
    starts = [Pose2D(0.2, 0.2, math.pi / 2), Pose2D(1.4, 0.2, math.pi / 2)]
    floor: list[PlanDriver] = []
    for indices, start in zip(share(strokes, [(0.2, 0.2), (1.4, 0.2)]), starts, strict=True):
        jobs = plan_jobs(strokes, indices, (start.x, start.y))
        floor.append(
            PlanDriver(make_pure_pursuit(limits), jobs, settings.latency, limits, floor, 0.25)
        )
    closest = [math.inf]

    def watch(_t: float, poses: list[Pose2D]) -> None:
        closest[0] = min(closest[0], math.dist((poses[0].x, poses[0].y), (poses[1].x, poses[1].y)))

    traces = simulate(floor, starts, settings, 5, make_unicycle_barrier(0.2), watch)
    assert all(t.finished_at is not None for t in traces)
    assert closest[0] >= 0.2
    assert all(any(t.pens) for t in traces)  # both drew
