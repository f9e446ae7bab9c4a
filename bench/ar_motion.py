"""AR registration while the robot turns, against the same robot standing, in Chromium.

One scene: `arena demo`'s simulated arena through the real server (the overhead camera rendered
live at 1080p 30 fps and located, the robots over TCP with their odometry, the video relay), the
robot's own camera rendered at 640x480 15 fps and served like the IP Webcam app — without
X-Timestamp, its frames published a constant `--latency` after capture and that latency
configured as the robot's `camera_latency_s`. /play in Chromium on robot2, which stands 0.5 m
west of the painted blue disc, facing it, and turns on the spot to and fro at `--rate` deg/s
through +-20 deg, then stands at four headings of the same sweep.

Measured from what the page drew: each new video frame's drawing buffer is read back in the task
that drew it (tests/view_kit.grab_view) with the overlay's magenta ring around the disc's floor
point; the ring's centroid minus the painted disc's, less the model's difference of the two
shapes at the frame's stamped pose (tests/overlay_kit.registrations), is where the overlay lands
against the paint, in video pixels (the view shows the 640x480 video 1.5x). Standing, that
offset is the localization's own (a few tenths of a pixel, varying with the heading: fitted as
a line in yaw over the standing headings); the displacement of a turning frame is its offset
minus the standing one at its heading. `steady`: frames captured more than 0.25 s from a reversal
of the wheels; `all`: every turning frame.

`--frame-poses off` stamps from the tracked POSES alone, as the relay did before FRAME_POSES.

Run: .venv/bin/python -m bench.ar_motion [--seconds 40] [--rate 30] [--latency 0.05]
"""

from __future__ import annotations

import argparse
import asyncio
import bisect
import contextlib
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from arena.app.keys import BUS, RELAY
from arena.bus import CAMERA_POSES, FRAME_POSES, POSES
from arena.cli.demo_run import running_demo
from arena.model.types import Pose2D, wrap_angle
from arena.sim.demo.live import DemoOptions
from arena.sim.ports import free_port_block
from tests.browser import CHROMIUM_ARGS, chromium_path
from tests.overlay_kit import VIEW, TickLog, drive, hold_the_lobby, player_with_rings, registrations
from tests.pg import make_temp_root
from tests.polling import eventually
from tests.view_kit import grab_view

VIDEO_SCALE = 1.5  # view pixels per video pixel: 640x480 covering the 960x540 player view
SWEEP = (-0.45, 0.25)  # headings (rad) the turn reverses at: the blue disc stays in view
STANDING = (-0.35, -0.1, 0.15)  # headings stood at
STEADY_S = 0.25
# The rows of the view the disc crosses, 0.5 m ahead on the floor at any heading of the sweep
# (shares of the height, from the top): read back alone, a third of the view.
BAND = (
    0.0,
    0.4,
    1.0,
    0.9,
)  # a frame this close to a reversal of the wheels is not of a steady turn


def _say(*words: object) -> None:
    """Progress on stderr (the JSON goes to stdout, last)."""
    print(f"{time.monotonic():.1f}", *words, file=sys.stderr, flush=True)


def _figures(values: list[float]) -> dict[str, float | int | None]:
    if not values:
        return {"n": 0, "p50": None, "p95": None, "max": None}
    a = np.asarray(values)
    return {
        "n": len(values),
        "p50": round(float(np.percentile(a, 50)), 2),
        "p95": round(float(np.percentile(a, 95)), 2),
        "max": round(float(a.max()), 2),
    }


async def _grab(page, mount) -> tuple[dict, list] | None:
    """The next drawn frame's stamped pose and the disc's registration in it (view px)."""
    grab = await grab_view(page, part=BAND)
    if not grab.own_pose:
        return None
    p = grab.pose
    pose = Pose2D(p["x"], p["y"], p["yaw"])
    view = np.zeros((VIEW.height, VIEW.width, 3), np.uint8)  # the band where it was drawn
    (x, y), (h, w) = grab.origin, grab.drawn.shape[:2]
    view[y : y + h, x : x + w] = grab.drawn
    try:  # off the event loop, which serves the cameras, the server and the other player
        found = await asyncio.to_thread(registrations, view, pose, mount, p.get("t"))
    except AssertionError:
        return p, []
    return p, [r for r in found if r.landmark == "blue-disc"]


class Session:
    """The robot, the page, and the offsets measured (view px)."""

    def __init__(self, demo, play, rate_deg_s: float) -> None:
        self.robot = demo.sim.robots[1]
        self.mount = demo.sim.config.robot(self.robot.name).camera_mount()
        self.play = play
        # On the spot, the floor taking the wheels' turn less their mean slip.
        model = self.robot.model
        self.wheel = math.radians(rate_deg_s) * model.wheel_distance_m / (2 * model.wheel_radius_m)
        self.wheel /= 1.0 - model.slip
        self.wheels = TickLog(self.robot)
        self.turning: list[tuple[float, np.ndarray, float]] = []  # capture t, offset, yaw
        self.standing: list[tuple[np.ndarray, float]] = []
        self.missing = 0
        self.unposed = 0  # frames drawn without a pose of their own
        self.displacements: list[tuple[float, float, float]] = []

    async def face_the_disc(self) -> None:
        """Facing east 0.5 m west of the blue disc (as tests/test_pages_overlay.py)."""
        robot, play = self.robot, self.play
        await drive(play, 1.0, -1.0)
        await eventually(lambda: robot.pose.yaw < 0.05, timeout_s=30)
        await drive(play, -2.0, -2.0)
        await eventually(lambda: robot.pose.x < -0.5, timeout_s=30)
        await drive(play, 0.0, 0.0)
        await play.wait_for_timeout(1500)

    async def _sweep(self) -> None:
        """Turn to and fro through SWEEP, reversing as the true heading passes its ends."""
        direction = 1.0
        await drive(self.play, -direction * self.wheel, direction * self.wheel)
        while True:
            yaw = wrap_angle(self.robot.pose.yaw)
            if (direction > 0 and yaw > SWEEP[1]) or (direction < 0 and yaw < SWEEP[0]):
                direction = -direction
                await drive(self.play, -direction * self.wheel, direction * self.wheel)
            await asyncio.sleep(0.005)

    async def turn(self, seconds: float) -> None:
        """Every frame drawn while turning for `seconds` (after a second of turning)."""
        sweeper = asyncio.create_task(self._sweep())
        try:
            await self.play.wait_for_timeout(1000)  # the video shown is of the turn by now
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                got = await _grab(self.play, self.mount)
                if got is None:
                    self.unposed += 1
                    continue
                pose, found = got
                self.missing += not found
                self.turning += [(pose["t"], np.array(r.error), pose["yaw"]) for r in found]
        finally:
            sweeper.cancel()

    async def stand(self, frames: int) -> None:
        """`frames` frames at each of the STANDING headings, the robot still."""
        robot, play = self.robot, self.play
        for heading in STANDING:
            sign = 1.0 if wrap_angle(heading - robot.pose.yaw) > 0 else -1.0
            await drive(play, -sign * self.wheel, sign * self.wheel)
            await eventually(
                lambda h=heading, s=sign: wrap_angle(h - robot.pose.yaw) * s <= 0,
                timeout_s=30,
                interval_s=0.005,
            )
            await drive(play, 0.0, 0.0)
            await eventually(lambda: robot.pose_at[2] == (0.0, 0.0), timeout_s=10)
            await play.wait_for_timeout(1000)  # the track settles
            for _ in range(frames):
                got = await _grab(play, self.mount)
                if got:
                    self.standing += [(np.array(r.error), got[0]["yaw"]) for r in got[1]]
            _say(f"stood at {heading:+.2f} rad: {len(self.standing)} frames")

    def figures(self) -> dict[str, object]:
        """Displacement of the turning frames from the standing offset at their heading."""
        if len(self.standing) < 4 or not self.turning:
            raise SystemExit(
                f"too few frames: {len(self.standing)} standing, {len(self.turning)} turning"
            )
        # The standing offset as a line in yaw (each component), from every standing frame.
        yaws = np.array([y for _, y in self.standing])
        offsets = np.array([o for o, _ in self.standing]) / VIDEO_SCALE
        design = np.column_stack([np.ones(len(yaws)), yaws])
        fit, *_ = np.linalg.lstsq(design, offsets, rcond=None)
        scatter = np.linalg.norm(offsets - design @ fit, axis=1)
        steady, everything = [], []
        for t, offset, yaw in self.turning:
            d = float(np.linalg.norm(offset / VIDEO_SCALE - (fit[0] + fit[1] * yaw)))
            everything.append(d)
            if self.wheels.steady(t, STEADY_S):
                steady.append(d)
        turning = [float(np.linalg.norm(o)) / VIDEO_SCALE for _, o, _ in self.turning]
        self.displacements = [
            (t, yaw, d) for (t, _, yaw), d in zip(self.turning, everything, strict=True)
        ]
        return {
            "displacement_vs_standing_px": {
                "steady": _figures(steady),
                "all": _figures(everything),
            },
            "standing_scatter_px": _figures(scatter.tolist()),
            "turning_offset_px": _figures(turning),
            "standing_offset_px": _figures(np.linalg.norm(offsets, axis=1).tolist()),
            "frames_without_the_disc": self.missing,
            "frames_without_their_pose": self.unposed,
        }


class Trace:
    """Every time and pose along the chain for robot2 (`--log`): the overhead camera's poses,
    FRAME_POSES and POSES against the simulator's truth, and each robot frame's true capture
    time, the relay's capture time, the bracketing FRAME_POSES and the pose stamped."""

    def __init__(self, demo, capture) -> None:
        self.rows: list[dict] = []
        self.demo = demo
        robot = demo.sim.robots[1]
        self.name = robot.name
        self.true_t: dict[int, float] = {}  # hash of a robot frame's JPEG -> capture time
        bus, relay = demo.app[BUS], demo.app[RELAY]
        for topic, kind in ((CAMERA_POSES, "camera"), (FRAME_POSES, "frame"), (POSES, "pose")):
            bus.subscribe(topic, lambda p, k=kind: self._pose(k, p))
        produce, publish = capture._produce, capture._publish

        def produced(t: float) -> bytes:
            tick = robot.pose_at  # the tick the renderer carries to t (read in this thread)
            data = produce(t)
            self.rows.append(
                {"kind": "fpv", "t": t, "tick_t": tick[0], "after_t": robot.pose_at[0]}
            )
            return data

        def published(frame) -> None:
            self.true_t[hash(frame.data)] = frame.t
            self.rows.append({"kind": "published", "t": frame.t, "at": time.monotonic()})
            publish(frame)

        capture._produce, capture._publish = produced, published
        stamp = relay._stamp

        def stamped(stream, data, size, captured, arrival) -> None:
            stamp(stream, data, size, captured, arrival)
            if stream.robot.name != self.name:
                return
            history = relay._measured.history(self.name)
            around = []
            if history is not None:
                times = history._times
                i = bisect.bisect_right(times, captured)
                around = [
                    (times[j], history._poses[j].yaw) for j in (i - 1, i) if 0 <= j < len(times)
                ]
            self.rows.append(
                {
                    "kind": "robot_frame",
                    "t": captured,
                    "arrival": arrival,
                    "true_t": self.true_t.get(hash(data)),
                    "yaw": (stream.header["pose"] or {}).get("yaw"),
                    "around": around,
                    "stamped_at": time.monotonic(),
                }
            )

        relay._stamp = stamped

    def _pose(self, kind: str, p) -> None:
        if p.robot == self.name:
            row = {"kind": kind, "t": p.t, "yaw": p.pose.yaw, "at": time.monotonic()}
            if kind == "camera":
                truth = [
                    poses for t, poses in list(self.demo.sim.renderer.truth) if abs(t - p.t) < 2e-6
                ]
                row["rendered_yaw"] = truth[0][self.name].yaw if truth else None
            self.rows.append(row)

    def write(self, path: Path, session: Session) -> None:
        """The rows with the true yaw (the ticks') at each row's t, and the turning frames."""
        rows = self.rows + [
            {"kind": "drawn", "t": t, "yaw": yaw, "d": d} for t, yaw, d in session.displacements
        ]
        for row in rows:
            true = session.wheels.pose(row["t"])
            row["true_yaw"] = None if true is None else true.yaw
            row["true_w"] = session.wheels.turn_rate(row["t"])
            if row.get("true_t") is not None:
                true = session.wheels.pose(row["true_t"])
                row["true_yaw_at_true_t"] = None if true is None else true.yaw
        row = {"kind": "reversals", "t": 0.0, "changes": session.wheels.changes}
        path.write_text("\n".join(json.dumps(r) for r in [*rows, row]) + "\n")


async def run(args: argparse.Namespace, root: Path) -> dict[str, object]:
    """The demo, Chromium on /play, the turn and the standing, and the figures."""
    from playwright.async_api import async_playwright

    options = DemoOptions(
        robots=2,
        port=free_port_block(1),
        data_dir=root / "demo",
        fpv_latency_s=args.latency,
        fpv_stamps=False,
    )
    located_ms: list[float] = []
    published_ms: list[float] = []
    async with async_playwright() as playwright:
        browser = await playwright.chromium.launch(
            executable_path=chromium_path(), headless=True, args=CHROMIUM_ARGS
        )
        try:
            async with running_demo(options) as demo:
                _say("demo running")
                app = demo.app
                hold_the_lobby(demo)
                if args.frame_poses == "off":
                    app[RELAY].add_frame_pose = lambda pose: None  # type: ignore[method-assign]
                app[BUS].subscribe(
                    CAMERA_POSES, lambda p: located_ms.append((time.monotonic() - p.t) * 1e3)
                )
                # How late the robot's camera really publishes each frame after its capture: the
                # latency is the configured one only while its render (a process of its own,
                # below the server's priority) takes less than that.
                capture = demo.sim.cameras["robot2"].capture
                assert capture is not None
                publish = capture._publish

                def published(frame) -> None:
                    published_ms.append((time.monotonic() - frame.t) * 1e3)
                    publish(frame)

                capture._publish = published  # type: ignore[method-assign]
                trace = Trace(demo, capture) if args.log else None
                async with player_with_rings(demo, browser) as play:
                    session = Session(demo, play, args.rate)
                    watcher = asyncio.create_task(session.wheels.run())
                    try:
                        _say("on /play; to the disc")
                        await session.face_the_disc()
                        _say("turning")
                        await session.turn(args.seconds)
                        _say(f"{len(session.turning)} turning frames; standing")
                        await session.stand(args.standing_frames)
                        _say(f"{len(session.standing)} standing frames")
                    finally:
                        watcher.cancel()
                        if trace is not None:
                            with contextlib.suppress(SystemExit):
                                session.figures()  # the displacements, when there are frames
                            trace.write(args.log, session)
                    relay = app[RELAY].stats()[session.robot.name]
                    _say(f"relay: {relay}, {session.unposed} frames without their pose")
                    figures = session.figures()
        finally:
            await browser.close()
    return {
        **figures,
        "turn_rate_deg_s": args.rate,
        "camera_latency_s": args.latency,
        "frame_poses": args.frame_poses,
        "relay_frames": relay["frames"],
        "relay_waited": relay["waited"],
        "relay_waited_out": relay["waited_out"],
        "overhead_capture_to_located_ms": _figures(located_ms),
        "robot_camera_capture_to_published_ms": _figures(published_ms),
        "load_average_1min": round(os.getloadavg()[0], 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=40.0, help="of turning")
    parser.add_argument("--rate", type=float, default=30.0, help="turn rate, deg/s")
    parser.add_argument("--latency", type=float, default=0.05, help="robot camera, s")
    parser.add_argument("--standing-frames", type=int, default=6, help="per heading")
    parser.add_argument("--frame-poses", choices=("on", "off"), default="on")
    parser.add_argument("--log", type=Path, help="per-frame times and poses (JSON lines)")
    args = parser.parse_args()
    root = make_temp_root("arena-bench-ar-")
    try:
        result = asyncio.run(run(args, root))
    finally:
        with contextlib.suppress(OSError):
            shutil.rmtree(root)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
