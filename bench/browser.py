"""Benchmark: the player view in headless Chromium with software WebGL; prints JSON.

At 960x540, a 15 fps first-person video (the simulator's renderer, a robot turning slowly) is
pushed over Socket.IO as binary frames (JPEG bytes untouched, a small header with the stamped
pose; one frame in flight, released by the page's ack) together with 30 Hz game snapshots in the
game server's format (50 zombies in front of the robot, bullets, pickups) to the whole player
(view, HUD, controls: the harness with `hud=1`). The page's own figures come from its
`FrameStats`: frame times between animation frames, and the time from a frame's arrival (the
Socket.IO event) to it being on screen with its overlay: the start of the first animation frame
after the one that drew it at which WebGL has finished drawing it (a fence after the draw has
signalled; `arrival_to_next_frame_ms` is the start of the next animation frame alone, which a
busy software GPU may not have finished by then), with the stages after the decode (`wait` for
the drawing animation frame, `draw` on the main thread, `gpu` until the fence). The page is
cross-origin isolated (arena/http/static.py's headers), so its clock has 5 µs steps instead of
100 µs ones: a frame of two 60 Hz refreshes reads 33.33 ms, not 33.3 or 33.4 at random.
`render_interval` is the pacer's refreshes per render at the end (web/play/pacing.js),
`frames_over_two_refreshes` the frames slower than 30 fps on the measured `refresh_ms`.
A first phase with the video alone is the baseline measured in the same run.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import socketio  # noqa: E402
from aiohttp import web  # noqa: E402
from aiohttp.test_utils import TestServer  # noqa: E402

from arena.http.static import setup_static  # noqa: E402
from arena.model.types import Pose2D  # noqa: E402
from arena.sim.fpv.floor import FloorTexture  # noqa: E402
from arena.sim.fpv.renderer import FpvRenderer  # noqa: E402
from arena.sim.fpv.world import (  # noqa: E402
    DEFAULT_INTRINSICS,
    DEFAULT_MOUNT,
    DEMO_BOUNDS,
    DEMO_WORLD,
)
from tests.browser import CHROMIUM_ARGS, chromium_path  # noqa: E402

WIDTH, HEIGHT = 960, 540
VIDEO_FPS = 15
GAME_HZ = 30
OFFSET = {"forward": 0.075, "right": -0.05, "up": -0.055}  # DEFAULT_MOUNT as arena.toml says it
MARKER_HEIGHT_M = 0.10
# Software WebGL in each; `--disable-gpu` (tests/browser.py) also makes the compositor software,
# which reads every WebGL frame back on the page's main thread.
GL_FLAGS = {
    "swiftshader": ["--use-gl=swiftshader", "--enable-unsafe-swiftshader"],
    "angle": ["--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
    "swiftshader-software-compositing": [
        "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
    ],
}  # fmt: skip


def robot_pose(t: float) -> Pose2D:
    """A robot at the arena's west side turning slowly left and right, looking east."""
    return Pose2D(-0.9, 0.0, 0.12 * math.sin(2 * math.pi * t / 8))


KINDS = ("walker", "runner", "brute")
STATES = ("spawn", "walk", "attack", "dying")


def zombies(t: float, count: int) -> dict:
    """`count` zombies in a fan 0.5-2 m in front of the robot, shuffling toward it, as columns
    (arena/game/snapshot.py's format: kind and state as indices)."""
    cols: dict[str, list] = {k: [] for k in ("id", "kind", "state", "x", "y", "heading", "phase")}
    for i in range(count):
        bearing = -0.32 + 0.64 * ((i * 0.618) % 1)
        distance = 0.55 + 1.4 * ((i * 0.382 + 0.05 * t) % 1)
        state = "attack" if distance < 0.7 else ("dying" if i % 17 == 16 else "walk")
        row = {
            "id": i,
            "kind": 1 if i % 3 == 0 else (2 if i % 7 == 0 else 0),
            "state": STATES.index(state),
            "x": round(-0.9 + distance * math.cos(bearing), 3),
            "y": round(distance * math.sin(bearing), 3),
            "heading": round(math.pi + bearing, 3),
            "phase": 0.0,
        }
        for key, value in row.items():
            cols[key].append(value)
    return cols


def game(t: float, count: int) -> dict:
    """A game snapshot in the server's shape: zombies, bullets flying east, pickups, players."""
    xs = [round(-0.8 + ((t * 1.5 + k * 0.3) % 1.8), 3) for k in range(5)]
    bullets = {"id": list(range(5)), "x": xs, "y": [0.05 * (k - 2) for k in range(5)]}
    bullets["heading"] = [0.0] * 5
    pickups = [
        {"id": 1, "kind": "health", "x": -0.2, "y": 0.25, "ttl_s": 9.0},
        {"id": 2, "kind": "rapid_fire", "x": 0.1, "y": -0.2, "ttl_s": 9.0},
    ]
    pose = robot_pose(t)
    players = [{"id": 1, "robot": "r1", "lives": 3, "score": 120, "rapid_fire": False,
                "pose": [pose.x, pose.y, pose.yaw]}]  # fmt: skip
    return {"round": 2, "score": 120, "players": players, "zombies": zombies(t, count),
            "bullets": bullets, "pickups": pickups}  # fmt: skip


WORLD = {
    "bounds": {"x_min": DEMO_BOUNDS.x_min, "y_min": DEMO_BOUNDS.y_min,
               "x_max": DEMO_BOUNDS.x_max, "y_max": DEMO_BOUNDS.y_max},
    "obstacles": [
        {"type": "box", "position": [0.3, 0.45], "size": [0.2, 0.1], "height": 0.1},
        {"type": "cylinder", "position": [0.4, -0.4], "size": 0.14, "height": 0.12},
    ],
    "zombie_kinds": [{"name": k} for k in KINDS],
    "zombie_states": list(STATES),
}  # fmt: skip


def video_frames(seconds: float) -> list[tuple[Pose2D, bytes]]:
    """Pre-rendered frames (the renderer's CPU is not the page's): `seconds` of 15 fps video."""
    renderer = FpvRenderer(FloorTexture(DEMO_WORLD), DEFAULT_INTRINSICS, DEFAULT_MOUNT)
    poses = [robot_pose(i / VIDEO_FPS) for i in range(int(seconds * VIDEO_FPS))]
    return [(pose, renderer.jpeg(pose)) for pose in poses]


class Feed:
    """The `/bench` namespace: camera on connect, then video frames and game snapshots."""

    def __init__(self, frames: list[tuple[Pose2D, bytes]]) -> None:
        self.sio = socketio.AsyncServer(async_mode="aiohttp")
        self.frames = frames
        self.zombies = 0
        self.sent = 0
        self.skipped = 0  # frame slots passed over because the page had not acked the last one
        self.sid: str | None = None
        self.in_flight = False
        self.sio.on("connect", self.connect, namespace="/bench")

    async def connect(self, sid: str, environ: dict) -> None:
        """A page joined: tell it the camera, as the game server does on join."""
        self.sid = sid
        camera = {
            "intrinsics": DEFAULT_INTRINSICS.message(),
            "offset": OFFSET,
            "baseHeight": MARKER_HEIGHT_M,
        }
        await self.sio.emit("camera", camera, to=sid, namespace="/bench")
        await self.sio.emit("world", {"world": WORLD, "player": 1}, to=sid, namespace="/bench")

    def _acked(self) -> None:
        self.in_flight = False

    async def run(self) -> None:
        """Video at 15 fps and game snapshots at 30 Hz on absolute deadlines."""
        start = time.monotonic()
        tick = 0
        while True:
            deadline = start + tick / GAME_HZ
            await asyncio.sleep(max(0.0, deadline - time.monotonic()))
            t = time.monotonic() - start
            if self.sid is None:
                tick += 1
                continue
            await self.sio.emit("game", game(t, self.zombies), to=self.sid, namespace="/bench")
            if tick % (GAME_HZ // VIDEO_FPS) == 0:
                if self.in_flight:
                    self.skipped += 1
                else:
                    pose, jpeg = self.frames[(tick // 2) % len(self.frames)]
                    header = {"pose": {"x": pose.x, "y": pose.y, "yaw": pose.yaw}, "seq": tick}
                    self.in_flight = True
                    self.sent += 1
                    await self.sio.emit(
                        "frame", (header, jpeg), to=self.sid, namespace="/bench",
                        callback=self._acked,
                    )  # fmt: skip
            tick += 1


async def measure(page, seconds: float) -> dict:
    """Reset the page's statistics, wait, read them."""
    await page.evaluate("harness.resetStats()")
    await asyncio.sleep(seconds)
    stats = await page.evaluate("harness.stats()")
    stats["zombies_on_screen"] = await page.evaluate("harness.zombiesOnScreen()")
    return stats


def rounded(value):
    """Figures to 0.1 (ms, fps)."""
    if isinstance(value, dict):
        return {k: rounded(v) for k, v in value.items()}
    return round(value, 1) if isinstance(value, float) else value


async def bench(
    zombie_count: int, seconds: float, baseline_s: float, gl: str, decoder: str = "auto"
) -> dict:
    """Run the feed and the page; measure the video alone, then with the zombies."""
    from playwright.async_api import async_playwright

    feed = Feed(video_frames(8.0))
    app = web.Application()
    setup_static(app)
    feed.sio.attach(app)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    runner = asyncio.create_task(feed.run())
    args = [a for a in CHROMIUM_ARGS if "swiftshader" not in a and a != "--disable-gpu"]
    args += GL_FLAGS[gl]
    try:
        async with async_playwright() as playwright:
            browser = await playwright.chromium.launch(
                executable_path=chromium_path(), headless=True, args=args
            )
            context = await browser.new_context(viewport={"width": WIDTH, "height": HEIGHT})
            page = await context.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            await page.goto(
                str(
                    server.make_url(
                        f"/static/play/harness.html?feed=/bench&hud=1&decoder={decoder}"
                    )
                )
            )
            await page.wait_for_function("harness.stats().video_frames > 0", timeout=30_000)
            renderer = await page.evaluate("harness.renderer()")
            await asyncio.sleep(2.0)  # shader compilation, JIT warm-up
            baseline = await measure(page, baseline_s)
            feed.zombies = zombie_count
            await asyncio.sleep(2.0)
            sent_before, skipped_before = feed.sent, feed.skipped
            loaded = await measure(page, seconds)
            await browser.close()
            if errors:
                raise RuntimeError(f"page errors: {errors}")
    finally:
        runner.cancel()
        await asyncio.gather(runner, return_exceptions=True)
        await server.close()
    result = {
        "fps": loaded["fps"],
        "frame_ms": loaded["frame_ms"],
        "arrival_to_screen_ms": loaded["arrival_to_screen_ms"],
        "zombies": zombie_count,
        "zombies_on_screen": loaded["zombies_on_screen"],
        "resolution_scale": loaded["resolution_scale"],
        "arrival_to_next_frame_ms": loaded["arrival_to_next_frame_ms"],
        "arrival_to_decoded_ms": loaded["arrival_to_decoded_ms"],
        "stages_ms": loaded["stages_ms"],
        "render_interval": loaded["render_interval"],
        "frames_over_two_refreshes": loaded["frames_over_two_refreshes"],
        "frames": loaded["frames"],
        "video_fps_sent": (feed.sent - sent_before) / seconds,
        "video_frames_drawn": loaded["video_frames"],
        "video_slots_skipped": feed.skipped - skipped_before,
        "baseline_video_only": {
            "fps": baseline["fps"],
            "render_interval": baseline["render_interval"],
            "frame_ms": baseline["frame_ms"],
            "arrival_to_screen_ms": baseline["arrival_to_screen_ms"],
            "arrival_to_next_frame_ms": baseline["arrival_to_next_frame_ms"],
            "stages_ms": baseline["stages_ms"],
        },
        "fps_p50_ratio_to_baseline": loaded["fps"]["p50"] / baseline["fps"]["p50"],
        "size": [WIDTH, HEIGHT],
        "gl": gl,
        "decoder": decoder,
        "webgl_renderer": renderer,
        "seconds": seconds,
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
    }
    # The display's refresh to the microsecond: what a two-refresh frame is, in fps.
    return {**rounded(result), "refresh_ms": round(loaded["refresh_ms"], 3)}


def main() -> None:
    """Parse flags, run, print one JSON object on the last line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--zombies", type=int, default=50)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--baseline-seconds", type=float, default=8.0)
    parser.add_argument("--gl", choices=sorted(GL_FLAGS), default="swiftshader")
    parser.add_argument("--decoder", choices=["auto", "bitmap", "imagedecoder"], default="auto")
    args = parser.parse_args()
    result = asyncio.run(
        bench(args.zombies, args.seconds, args.baseline_seconds, args.gl, args.decoder)
    )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
