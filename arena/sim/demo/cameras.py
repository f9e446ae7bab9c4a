"""The demo's cameras rendered in processes of their own (arena.sim.render_worker).

`OverheadProcess` is the overhead camera (a `LiveOverhead` in a child): each frame the parent sends
every robot's physics state (tick time, pose, body speeds) and gets the JPEG and the true poses at
the capture time back, kept in `truth` and `frame_s` as `LiveOverhead` keeps them. `FpvProcess`
renders every robot's first-person camera in one more child, from the robots' poses at the
capture time, at a lower priority (`FPV_NICE`): on one small machine the players' video yields the
CPU to the overhead camera and the server that locates the robots from it, as phones of their own
would never take it.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable, Mapping, Sequence

from arena.model.types import Pose2D
from arena.sim.fpv.camera import fleet_cameras
from arena.sim.fpv.world import FpvWorld
from arena.sim.overhead.live import TRUTH_FRAMES, LiveOverhead, LiveRobot, State, live_spec
from arena.sim.overhead.scene import SceneSpec
from arena.sim.render_worker import RenderWorker

FPV_NICE = 10
Ticks = tuple[State, ...]  # LiveRobot.state(): the latest ticks' times, poses and (v, w)


def _no_state() -> Ticks:
    """The state of a robot shape before its first frame (never called: a frame sends it)."""
    raise LookupError("no robot state sent yet")


def overhead_renderer(
    spec: SceneSpec, robots: tuple[LiveRobot, ...]
) -> Callable[[float, Mapping[str, Ticks]], tuple[bytes, dict[str, Pose2D], float]]:
    """In the child: the overhead renderer; a call (t, states) gives (JPEG, true poses, seconds)."""
    states: dict[str, Ticks] = {}
    live = [dataclasses.replace(r, state=_reader(states, r.name)) for r in robots]
    renderer = LiveOverhead(live_spec(spec, live))

    def render(t: float, now: Mapping[str, Ticks]) -> tuple[bytes, dict[str, Pose2D], float]:
        states.update(now)
        data = renderer.jpeg(t)
        return data, renderer.truth[-1][1], renderer.frame_s[-1]

    return render


def _reader(states: Mapping[str, Ticks], name: str) -> Callable[[], Ticks]:
    """`LiveRobot.state` from the latest states sent."""
    return lambda: states[name]


class OverheadProcess:
    """`jpeg(t)` as `LiveOverhead`'s, rendered in a child; `start()` first (blocking: seconds)."""

    def __init__(self, spec: SceneSpec, robots: Sequence[LiveRobot]) -> None:
        """The robots' `state()` is read here, in the parent, at each frame."""
        self._states = {r.name: r.state for r in robots}
        shapes = tuple(dataclasses.replace(r, state=_no_state) for r in robots)
        self.worker = RenderWorker(overhead_renderer, spec, shapes)
        self.frame_s: deque[float] = deque(maxlen=TRUTH_FRAMES)  # the child's render + encode
        self.truth: deque[tuple[float, dict[str, Pose2D]]] = deque(maxlen=TRUTH_FRAMES)

    def start(self) -> None:
        """Start the child and build the scene there."""
        self.worker.start()

    def close(self) -> None:
        """Stop the child."""
        self.worker.close()

    def jpeg(self, t: float) -> bytes:
        """The frame of capture time t (mid-exposure), what the camera's producer calls."""
        states = {name: state() for name, state in self._states.items()}
        data, poses, seconds = self.worker(t, states)
        self.truth.append((t, poses))
        self.frame_s.append(seconds)
        return data


def fpv_renderer(
    names: tuple[str, ...], world: FpvWorld
) -> Callable[[str, float, Mapping[str, Pose2D]], bytes]:
    """In the child: every robot's camera; a call (name, t, poses) gives that camera's JPEG."""
    poses: dict[str, Pose2D] = {}
    cameras = fleet_cameras(names, lambda t: poses, world)  # the poses sent are those at t

    def render(name: str, t: float, now: Mapping[str, Pose2D]) -> bytes:
        poses.clear()
        poses.update(now)
        return cameras[name](t)

    return render


class FpvProcess:
    """Every robot's first-person camera in one child; `jpeg(name, t)` renders one frame."""

    def __init__(
        self,
        names: Sequence[str],
        poses: Callable[[float], Mapping[str, Pose2D]],
        world: FpvWorld,
    ) -> None:
        """`poses(t)`: every robot's pose at capture time t by name, read here at each frame."""
        self._poses = poses
        self.worker = RenderWorker(fpv_renderer, tuple(names), world, nice=FPV_NICE)

    def start(self) -> None:
        """Start the child and paint the floor there."""
        self.worker.start()

    def close(self) -> None:
        """Stop the child."""
        self.worker.close()

    def jpeg(self, name: str, t: float) -> bytes:
        """One frame of robot `name`'s camera at capture time t."""
        return self.worker(name, t, dict(self._poses(t)))
