"""AR registration while the robot turns, against the same robot standing, in Chromium.

One scene: `arena demo`'s simulated arena through the real server (the overhead camera rendered
live at 1080p 30 fps and located, the robots over TCP with their odometry, the video relay), the
robot's own camera rendered at 640x480 15 fps and served like the IP Webcam app — without
X-Timestamp, its frames sent a constant `--latency` after capture by a process of their own
(arena.sim.ipwebcam.relayed: a frame rendered too late for that is dropped) and that latency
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
from arena.model.fpv import project_world_points
from arena.model.types import Pose2D, wrap_angle
from arena.sim.demo.live import DemoOptions
from arena.sim.fpv.world import DEFAULT_INTRINSICS
from arena.sim.ports import free_port_block
from tests.browser import CHROMIUM_ARGS, chromium_path
from tests.overlay_kit import VIEW, TickLog, drive, hold_the_lobby, player_with_rings, registrations
from tests.pg import make_temp_root
from tests.polling import eventually
from tests.view_kit import grab_view

VIDEO_SCALE = 1.5  # view pixels per video pixel: 640x480 covering the 960x540 player view
SWEEP = (-0.45, 0.25)  # headings (rad) the turn reverses at: the blue disc stays in view
STANDING = (-0.35, -0.1, 0.15)  # headings stood at
STEADY_S = 0.25  # a frame this close to a reversal of the wheels is not of a steady turn
ON_TIME_S = 0.002  # a robot-camera frame arriving this much past its latency is still on time
# The part of the view the disc crosses, 0.5 m ahead on the floor at any heading of the sweep
# (x0, y0, x1, y1 as shares of the view, from the top left): read back alone.
BAND = (0.0, 0.4, 1.0, 0.9)


def _say(*words: object) -> None:
    """Progress on stderr (the JSON goes to stdout, last)."""
    print(f"{time.monotonic():.1f}", *words, file=sys.stderr, flush=True)


def _figures(values: list[float], signed: bool = False) -> dict[str, float | int | None]:
    """n, p50, p95 and max of `values` (`signed`: also p5 and min)."""
    if not values:
        return {"n": 0, "p50": None, "p95": None, "max": None}
    a = np.asarray(values)
    low = {"min": round(float(a.min()), 2), "p5": round(float(np.percentile(a, 5)), 2)}
    return {
        "n": len(values),
        **(low if signed else {}),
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
        self.turned = (math.inf, -math.inf)  # when the turning frames were read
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
            self.turned = (time.monotonic(), end)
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

    def figures(self, chain: Chain) -> dict[str, object]:
        """Displacement of the turning frames from the standing offset at their heading: all of
        them, those whose robot-camera frame came at its configured latency (`on_time`), and,
        in an A/B run, those stamped with and without FRAME_POSES."""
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
        self.displacements = [
            (t, yaw, float(np.linalg.norm(offset / VIDEO_SCALE - (fit[0] + fit[1] * yaw))))
            for t, offset, yaw in self.turning
        ]

        def displacement(keep=lambda frame: True) -> dict[str, object]:
            kept = [(t, d) for t, _, d in self.displacements if keep(chain.frame(t))]
            return {
                "steady": _figures([d for t, d in kept if self.wheels.steady(t, STEADY_S)]),
                "all": _figures([d for _, d in kept]),
            }

        turning = [float(np.linalg.norm(o)) / VIDEO_SCALE for _, o, _ in self.turning]
        figures: dict[str, object] = {
            "displacement_vs_standing_px": displacement(),
            "on_time_displacement_vs_standing_px": displacement(chain.on_time),
            "on_time_frames": sum(chain.on_time(chain.frame(t)) for t, _, _ in self.turning),
        }
        if chain.ab:
            for mode in ("on", "off"):
                figures[f"frame_poses_{mode}"] = {
                    "all_frames": displacement(lambda f, m=mode: f.get("mode") == m),
                    "on_time": displacement(
                        lambda f, m=mode: f.get("mode") == m and chain.on_time(f)
                    ),
                }
        return {
            **figures,
            "standing_scatter_px": _figures(scatter.tolist()),
            "turning_offset_px": _figures(turning),
            "standing_offset_px": _figures(np.linalg.norm(offsets, axis=1).tolist()),
            "frames_without_the_disc": self.missing,
            "frames_without_their_pose": self.unposed,
        }


class Chain:
    """Every time and pose along the chain for robot2: each robot frame's true capture time,
    when it was rendered and when it reached the relay (the kernel's stamp: the phone process
    sent it then, over loopback), the relay's capture time for it, the FRAME_POSES around it
    and the pose stamped; for `--log` also the overhead camera's poses, FRAME_POSES and POSES,
    against the simulator's truth. `ab`: the relay stamps every other frame without FRAME_POSES
    (from POSES at arrival, as before them), so one run compares both under the same load."""

    def __init__(self, demo, capture, latency_s: float, ab: bool) -> None:
        self.rows: list[dict] = []
        self.demo = demo
        self.ab = ab
        self.latency_s = latency_s
        robot = demo.sim.robots[1]
        self.name = robot.name
        self.rendered: dict[int, tuple[float, float]] = {}  # JPEG hash -> capture t, rendered
        self.frames: dict[float, dict] = {}  # the relay's capture time -> its robot_frame row
        bus = demo.app[BUS]
        for topic, kind in ((CAMERA_POSES, "camera"), (FRAME_POSES, "frame"), (POSES, "pose")):
            bus.subscribe(topic, lambda p, k=kind: self._pose(k, p))
        self._hook_camera(robot, capture)
        self._hook_relay(demo.app[RELAY])

    def _hook_camera(self, robot, capture) -> None:
        """Each robot-camera frame's render (the tick it was drawn from, when it was done)."""
        produce, publish = capture._produce, capture._show

        def produced(t: float) -> bytes:
            tick = robot.pose_at  # the tick the renderer carries to t (read in this thread)
            data = produce(t)
            self.rows.append(
                {"kind": "fpv", "t": t, "tick_t": tick[0], "after_t": robot.pose_at[0]}
            )
            return data

        def published(frame) -> None:
            self.rendered[hash(frame.data)] = (frame.t, time.monotonic())
            publish(frame)

        capture._produce, capture._show = produced, published

    def _hook_relay(self, relay) -> None:
        """Each frame the relay stamps (and, A/B, every other one without FRAME_POSES)."""
        ab = self.ab
        take, stamp, pose_at = relay._take, relay._stamp, relay.pose_at
        modes: dict[float, str] = {}  # the relay's capture time -> stamped with FRAME_POSES?
        wait = relay._pose_wait

        def taken(stream, frame) -> bool:
            if stream.robot.name == self.name and ab:
                captured = frame.t if frame.stamped else frame.t - stream.robot.camera_latency_s
                modes[captured] = "on" if stream.frames % 2 else "off"
                relay._pose_wait = wait if modes[captured] == "on" else 0.0
            try:
                return take(stream, frame)
            finally:
                relay._pose_wait = wait

        def posed(name: str, t: float):
            if name == self.name and modes.get(t) == "off":
                pose = relay._poses.at(name, t)
                return None if pose is None else {"x": pose.x, "y": pose.y, "yaw": pose.yaw}
            return pose_at(name, t)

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
            true_t, rendered_at = self.rendered.get(hash(data), (None, None))
            row = {
                "kind": "robot_frame",
                "t": captured,
                "arrival": arrival,
                "true_t": true_t,
                "rendered": rendered_at,
                "mode": modes.pop(captured, "on"),
                "pose": stream.header["pose"],
                "yaw": (stream.header["pose"] or {}).get("yaw"),
                "around": around,
                "stamped_at": time.monotonic(),
            }
            self.rows.append(row)
            self.frames[round(captured, 6)] = row

        relay._take, relay._stamp, relay.pose_at = taken, stamped, posed

    def frame(self, t: float) -> dict:
        """The robot_frame row of the frame the relay stamped with capture time t ({} if none)."""
        return self.frames.get(round(t, 6), {})

    def on_time(self, frame: dict) -> bool:
        """Whether the frame reached the relay at its configured latency (within 2 ms): the
        constant latency the relay assumes. A later one is the simulated phone falling behind,
        which no unstamped camera's receiver can see."""
        if frame.get("true_t") is None or frame.get("arrival") is None:
            return False
        return frame["arrival"] - frame["true_t"] - self.latency_s <= ON_TIME_S

    def _pose(self, kind: str, p) -> None:
        if p.robot == self.name:
            row = {"kind": kind, "t": p.t, "yaw": p.pose.yaw, "at": time.monotonic()}
            if kind == "camera":
                truth = [
                    poses for t, poses in list(self.demo.sim.renderer.truth) if abs(t - p.t) < 2e-6
                ]
                row["rendered_yaw"] = truth[0][self.name].yaw if truth else None
            self.rows.append(row)

    def times(self, session: Session) -> dict[str, object]:
        """Each time along the chain against the simulator's truth, in ms. For the overhead
        camera's poses, FRAME_POSES and POSES in steady turning: the yaw error over the true turn
        rate (+: the pose is of a later moment than its time says). For each robot frame: the
        relay's capture time less the true one, how late it reached the relay (past its
        latency) and how long after its capture it had been rendered."""
        wheels = session.wheels
        offsets: dict[str, list[float]] = {"camera": [], "frame": [], "pose": []}
        for row in self.rows:
            if row["kind"] not in offsets or not wheels.steady(row["t"], STEADY_S):
                continue
            true, w = wheels.pose(row["t"]), wheels.turn_rate(row["t"])
            if true is not None and w is not None and abs(w) > 0.3:
                offsets[row["kind"]].append(wrap_angle(row["yaw"] - true.yaw) / w * 1e3)
        frames = [
            r
            for r in self.rows
            if r["kind"] == "robot_frame" and r["true_t"] is not None and r["rendered"]
        ]
        return {
            **self._stamping(session),
            "overhead_pose_time_offset_ms": _figures(offsets["camera"], signed=True),
            "frame_pose_time_offset_ms": _figures(offsets["frame"], signed=True),
            "tracked_pose_time_offset_ms": _figures(offsets["pose"], signed=True),
            "robot_frame_capture_time_error_ms": _figures(
                [(r["t"] - r["true_t"]) * 1e3 for r in frames], signed=True
            ),
            "robot_frame_arrived_late_ms": _figures(
                [(r["arrival"] - r["true_t"] - self.latency_s) * 1e3 for r in frames], True
            ),
            "robot_frame_rendered_after_capture_ms": _figures(
                [(r["rendered"] - r["true_t"]) * 1e3 for r in frames]
            ),
        }

    def _stamping(self, session: Session) -> dict[str, object]:
        """Every robot frame the relay stamped while the robot turned, drawn or not: how far a
        floor point 0.5 m ahead lands between the stamped pose and the true pose at the frame's
        true capture time, in video pixels (what the page, which draws the stamped pose, is
        off by): steady and all, on time or not, and per half of an A/B run."""
        start, end = session.turned
        errors = []  # (px, steady, on time, mode)
        for row in self.rows:
            if row["kind"] != "robot_frame" or not (start <= row["stamped_at"] <= end):
                continue
            true = None if row["true_t"] is None else session.wheels.pose(row["true_t"])
            if true is None or not row["pose"]:
                continue
            stamped = Pose2D(row["pose"]["x"], row["pose"]["y"], row["pose"]["yaw"])
            ahead = np.array(
                [[true.x + 0.5 * math.cos(true.yaw), true.y + 0.5 * math.sin(true.yaw), 0.0]]
            )
            a, b = (
                project_world_points(ahead, pose, session.mount, DEFAULT_INTRINSICS, False)
                for pose in (stamped, true)
            )
            steady = session.wheels.steady(row["true_t"], STEADY_S)
            errors.append((float(np.linalg.norm(a - b)), steady, self.on_time(row), row["mode"]))

        def split(keep=lambda e: True) -> dict[str, object]:
            kept = [e for e in errors if keep(e)]
            return {
                "steady": _figures([e[0] for e in kept if e[1]]),
                "all": _figures([e[0] for e in kept]),
            }

        figures: dict[str, object] = {
            "stamped_pose_error_px": split(),
            "on_time_stamped_pose_error_px": split(lambda e: e[2]),
        }
        if self.ab:
            for mode in ("on", "off"):
                figures[f"frame_poses_{mode}_stamped_pose_error_px"] = {
                    "all_frames": split(lambda e, m=mode: e[3] == m),
                    "on_time": split(lambda e, m=mode: e[3] == m and e[2]),
                }
        return figures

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
    rendered_ms: list[float] = []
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
                    app[RELAY]._pose_wait = 0.0  # as before FRAME_POSES: stamped at arrival
                app[BUS].subscribe(
                    CAMERA_POSES, lambda p: located_ms.append((time.monotonic() - p.t) * 1e3)
                )
                # How long the robot's camera takes to render a frame after its capture: its
                # phone sends it at the configured latency only when the render (a process of
                # its own, below the server's priority) took less than that.
                capture = demo.sim.cameras["robot2"].capture
                assert capture is not None
                publish = capture._show

                def rendered(frame) -> None:
                    rendered_ms.append((time.monotonic() - frame.t) * 1e3)
                    publish(frame)

                capture._show = rendered  # type: ignore[method-assign]
                chain = Chain(demo, capture, args.latency, ab=args.frame_poses == "ab")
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
                        if args.log:
                            with contextlib.suppress(SystemExit):
                                session.figures(chain)  # the displacements, when there are frames
                            chain.write(args.log, session)
                    relay = app[RELAY].stats()[session.robot.name]
                    _say(f"relay: {relay}, {session.unposed} frames without their pose")
                    figures = {**session.figures(chain), **chain.times(session)}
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
        "robot_camera_frames_rendered": capture.produced,
        "robot_camera_capture_to_rendered_ms": _figures(rendered_ms),
        "load_average_1min": round(os.getloadavg()[0], 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=40.0, help="of turning")
    parser.add_argument("--rate", type=float, default=30.0, help="turn rate, deg/s")
    parser.add_argument("--latency", type=float, default=0.05, help="robot camera, s")
    parser.add_argument("--standing-frames", type=int, default=6, help="per heading")
    parser.add_argument(
        "--frame-poses",
        choices=("on", "off", "ab"),
        default="on",
        help="ab: every other frame without them, in the same run",
    )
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
