"""The live overhead renderer draws what the full scene renderer draws, only faster."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from arena.model.types import Pose2D
from arena.sim.demo.arena import overhead_spec
from arena.sim.overhead.live import LiveOverhead, LiveRobot
from arena.sim.overhead.scene import DriveSegment, SceneRenderer, ScriptedRobot

STANDING = (
    ScriptedRobot("a", 11, Pose2D(0.3, 0.2, 0.4)),
    ScriptedRobot("b", 12, Pose2D(-0.45, -0.25, 2.5)),
    ScriptedRobot("c", 13, Pose2D(0.5, -0.3, -1.0)),
)


@pytest.fixture(scope="module")
def quiet_spec():
    """The demo's overhead camera with standing robots and no sensor noise."""
    return replace(overhead_spec(), robots=STANDING, noise_sigma=0.0)


def test_standing_robots_look_as_the_full_renderer_draws_them(quiet_spec) -> None:
    full = cv2.cvtColor(SceneRenderer(quiet_spec).render(1.0), cv2.COLOR_BGR2GRAY)
    live = LiveOverhead(quiet_spec).render_gray(1.0)
    diff = np.abs(full.astype(int) - live.astype(int))
    # Fixed-point lens maps and light gains round differently: a grey level or two, no shapes.
    assert np.percentile(diff, 99.9) <= 3 and diff.mean() < 0.5, (diff.mean(), diff.max())


def test_a_moving_robot_is_blurred_where_it_drives_and_the_floor_is_restored(quiet_spec) -> None:
    mover = ScriptedRobot("m", 14, Pose2D(0.0, 0.3, 0.0), (DriveSegment(10.0, 1.0, 0.0),))
    spec = replace(quiet_spec, robots=(mover,))
    live = LiveOverhead(spec)
    empty = LiveOverhead(replace(spec, robots=())).render_gray(0.0)
    frames = [live.render_gray(t) for t in (0.2, 0.4)]
    standing = LiveOverhead(replace(spec, robots=(replace(mover, schedule=()),)))
    sharp = standing.render_gray(0.0)
    changed = [np.argwhere(np.abs(f.astype(int) - empty.astype(int)) > 20) for f in frames]
    # The robot moved +x between the frames (image x grows with world x here).
    assert changed[1][:, 1].mean() > changed[0][:, 1].mean() + 100

    # Driving 1 m/s it is smeared over ~33 mm along x: softer edges across x than standing.
    def hard_edges(frame: np.ndarray) -> int:
        near = np.argwhere(np.abs(frame.astype(int) - empty.astype(int)) > 20)
        (y0, x0), (y1, x1) = near.min(axis=0), near.max(axis=0) + 1
        return int((np.abs(np.diff(frame[y0:y1, x0:x1].astype(int), axis=1)) > 60).sum())

    assert hard_edges(frames[0]) < 0.5 * hard_edges(sharp)
    # Far from the robot each frame is the bare floor (what one frame drew is erased).
    far = np.ones(empty.shape, bool)
    for c in changed:
        y0, x0 = c.min(axis=0) - 40
        y1, x1 = c.max(axis=0) + 40
        far[max(y0, 0) : y1, max(x0, 0) : x1] = False
    assert all(np.array_equal(f[far], empty[far]) for f in frames)


def test_a_live_robot_is_drawn_from_the_tick_at_or_before_the_capture_time() -> None:
    """A frame is rendered a little after its capture time: a tick that reversed the turn in
    between is not carried back to it with its new speeds (nor is the latest tick before it
    passed over for an older one)."""
    before = (10.0, Pose2D(0.0, 0.0, 0.1), (0.0, 0.5))
    reversed_turn = (10.05, Pose2D(0.0, 0.0, 0.125), (0.0, -0.5))
    robot = LiveRobot("r", 4, lambda: (before, reversed_turn))
    assert robot.pose(10.04).yaw == pytest.approx(0.1 + 0.5 * 0.04)
    assert robot.pose(10.06).yaw == pytest.approx(0.125 - 0.5 * 0.01)
    assert robot.pose(9.99).yaw == pytest.approx(0.1 - 0.5 * 0.01)  # before all it knows
