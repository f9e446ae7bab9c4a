"""The player page's overlay against the robot's own video in the demo's simulated arena, read
back from screenshots: the painted discs of the first-person cameras' floor and the overlay's
magenta rings around the same floor points (web/play/world.js `setMarkers(.., {rings: true})`),
both found in one screenshot of the page, so what is compared is what a player sees."""

from __future__ import annotations

import asyncio
import bisect
import contextlib
import dataclasses
import math
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import socketio

from arena.app.keys import SEATS
from arena.cli.demo_run import RunningDemo
from arena.model.fpv import CameraMount, camera_centre, project_world_points
from arena.model.kinematics import body_speeds, move
from arena.model.types import Pose2D
from arena.sim.fpv.world import DEFAULT_INTRINSICS, DEMO_LANDMARKS
from tests.fpv_kit import (
    centroid,
    colour_mask,
    disc,
    expected_centroid,
    polygon_area_centroid,
    view_intrinsics,
)
from tests.game_server_kit import Browser
from tests.operator_kit import operator_cookie
from tests.pages_kit import PLAYER, play_from_home
from tests.polling import eventually
from tests.view_kit import hold_full_resolution

DISCS = [lm for lm in DEMO_LANDMARKS if lm.shape == "disc"]
DISC_RADIUS_M = 0.04  # the painted discs are 0.08 m across
RING_RADIUS_M = 0.065  # the overlay's rings: 0.049-0.065 m, clear of the painted disc
RING_INNER = 0.75  # world.js RING_INNER
MAGENTA = (255, 0, 255)  # BGR of the rings (unlit)
VIEW = view_intrinsics(DEFAULT_INTRINSICS, PLAYER["width"], PLAYER["height"])
MARGIN_PX = 30  # a ring counts when this far inside the view (the video is ~0.2 s old)
SEARCH_PX = 40  # how far beyond where the true pose puts a ring its pixels are looked for
NEAR_M = 0.8  # discs further from the camera are a few pixels tall (it is 4.5 cm above the floor)


@dataclass(frozen=True)
class Registration:
    """One disc in one screenshot, in pixels: `error_px` the overlay's ring centre minus the
    painted disc's centre in the video, less the model's difference of the two shapes' centroids
    (perspective moves an annulus's centroid a little differently from a disc's): what a player
    sees. `page_px`: the ring against the model's projection of the pose stamped on the frame
    (the page's own part); `video_px`: the painted disc against the model's projection of the
    pose stamped on the frame (the server's part: localization and stamping)."""

    landmark: str
    error_px: float
    error: tuple[float, float]  # error_px as a vector (x right, y down)
    page_px: float
    video_px: float
    pose: Pose2D  # the pose stamped on the frame shown
    t: float | None  # its capture time (the server's clock)

    def __str__(self) -> str:
        return (
            f"{self.landmark} {self.error_px:.2f} px (page {self.page_px:.2f}, video against"
            f" its stamp {self.video_px:.2f}) at yaw {self.pose.yaw:.3f}"
        )


def _ring_model(
    x: float, y: float, pose: Pose2D, mount: CameraMount
) -> tuple[np.ndarray, np.ndarray] | None:
    """The model's centroid of a ring marker's pixels and the mask of the view around it
    (`SEARCH_PX` beyond its outline); None unless the ring is well inside the view."""
    angles = np.linspace(0, 2 * math.pi, 256, endpoint=False)
    shapes = []  # (area, centroid) of the outer and the inner disc
    for radius in (RING_RADIUS_M, RING_RADIUS_M * RING_INNER):
        outline = np.column_stack(
            [x + radius * np.cos(angles), y + radius * np.sin(angles), np.zeros(len(angles))]
        )
        pixels = project_world_points(outline, pose, mount, VIEW, False)
        inside = (pixels[:, 0] > MARGIN_PX) & (pixels[:, 0] < VIEW.width - MARGIN_PX)
        inside &= (pixels[:, 1] > MARGIN_PX) & (pixels[:, 1] < VIEW.height - MARGIN_PX)
        if not (np.all(np.isfinite(pixels)) and inside.all()):
            return None
        if not shapes:
            (x0, y0), (x1, y1) = np.round(pixels.min(axis=0)), np.round(pixels.max(axis=0))
        shapes.append(polygon_area_centroid(pixels))
    (outer, outer_c), (inner, inner_c) = shapes
    window = np.zeros((VIEW.height, VIEW.width), bool)
    rows = slice(max(int(y0) - SEARCH_PX, 0), int(y1) + SEARCH_PX)
    window[rows, max(int(x0) - SEARCH_PX, 0) : int(x1) + SEARCH_PX] = True
    return (outer * outer_c - inner * inner_c) / (outer - inner), window


def registrations(
    shot: np.ndarray, pose: Pose2D, mount: CameraMount, t: float | None = None
) -> list[Registration]:
    """Each painted disc near the camera whose ring is well inside the view in a screenshot
    (BGR) of the player view showing a frame stamped with `pose` (captured at `t`)."""
    found = []
    rings = colour_mask(shot, MAGENTA)
    eye = camera_centre(pose, mount)
    for landmark in DISCS:
        if math.hypot(landmark.x - eye[0], landmark.y - eye[1]) > NEAR_M:
            continue
        model = _ring_model(landmark.x, landmark.y, pose, mount)
        if model is None:
            continue
        ring_model, window = model
        disc_model = expected_centroid(
            disc(landmark.x, landmark.y, DISC_RADIUS_M), pose, mount, VIEW
        )
        assert disc_model is not None
        painted_mask, ring_mask = colour_mask(shot, landmark.colour) & window, rings & window
        assert painted_mask.sum() > 20 and ring_mask.sum() > 20, (
            f"{landmark.name} ({painted_mask.sum()} px) or its ring ({ring_mask.sum()} px) is"
            f" missing near {ring_model.round()} (where {pose} puts the ring)"
        )
        painted, ring = centroid(painted_mask), centroid(ring_mask)
        error = (ring - painted) - (ring_model - disc_model)
        found.append(
            Registration(
                landmark.name,
                float(np.linalg.norm(error)),
                (float(error[0]), float(error[1])),
                float(np.linalg.norm(ring - ring_model)),
                float(np.linalg.norm(painted - disc_model)),
                pose,
                t,
            )
        )
    return found


_HOLD = """async (hold) => {
  const view = arenaPlayer.player.view;
  const raf = () => new Promise((r) => requestAnimationFrame(r));
  if (hold) {
    view.pushFrameShown ??= view.pushFrame;
    view.pushFrame = async () => false; // frames arriving now are dropped: the one shown stays
    // A frame on its way (being decoded, decoded or waited for by a render) is drawn first.
    while (view.decoding > 0 || view.waiting || view.pending) await raf();
    // Two animation frames: what is on screen is the last frame's render, video and overlay.
    await raf();
    await raf();
    return view.pose;
  }
  view.pushFrame = view.pushFrameShown;
  return null;
}"""


async def still(page: Any) -> tuple[np.ndarray, Pose2D, float | None]:
    """A screenshot of the page holding the video frame it shows (new ones are dropped for a
    moment), that frame's stamped pose and capture time: the screenshot is one frame of video
    and the overlay the page draws over it, and the pose is the one stamped on that frame."""
    p = await page.evaluate(_HOLD, True)
    try:
        shot = await screenshot(page)
    finally:
        await page.evaluate(_HOLD, False)
    return shot, Pose2D(p["x"], p["y"], p["yaw"]), p.get("t")


async def screenshot(page: Any) -> np.ndarray:
    """The page as it is on screen, BGR."""
    png = await page.screenshot(type="png")
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)


@asynccontextmanager
async def player_with_rings(demo: RunningDemo, browser: Any) -> AsyncIterator[Any]:
    """/play in `browser` on robot2 (robot1 is taken by a Python player who never says ready,
    so the lobby waits and nothing but the robot moves; robot1's camera is stopped), the video at full resolution, rings
    around the painted discs' floor points and the HUD hidden (the screenshot's view is the
    WebGL canvas: video and overlay)."""
    base = demo.sim.base_url
    operator, other = Browser(base), Browser(base)
    stay: asyncio.Task[None] | None = None
    try:
        console = await operator.connect(
            "/operator", await operator_cookie(base, demo.sim.password)
        )
        assert (await console.call("countdown", {"seconds": None}, namespace="/operator"))["ok"]

        async def tracked() -> bool:
            _, body = await other.get("/api/robots")
            return all(
                r["pose"] and not r["pose"]["stale"] and (r["link"] or {}).get("connected")
                for r in body["robots"]
            )

        await eventually(tracked, timeout_s=60, interval_s=0.25)
        assert (await other.start())["robot"] == "robot1"
        await other.connect("/game")  # connected, so its seat stays; never ready
        # On a loaded machine its socket has been seen to close: connected again at once, its
        # player stays in the lobby, else the page's, alone and ready, starts a game.
        stay = asyncio.create_task(_stay_connected(other))
        # Its phone is off: only robot2's camera renders.
        await demo.sim.phones["robot1"].stop()
        await demo.sim.cameras["robot1"].stop()
        context = await browser.new_context(viewport=PLAYER)
        page = await context.new_page()
        await page.goto(f"{base}/")
        await play_from_home(page, base)
        await page.wait_for_function(
            "window.arenaPlayer?.player.view.stats.arrivalMs.n >= 3", timeout=120_000
        )
        await hold_full_resolution(page)
        rings = [[lm.x, lm.y, RING_RADIUS_M] for lm in DISCS]
        await page.evaluate(
            "m => arenaPlayer.player.view.world.setMarkers(m, {rings: true})", rings
        )
        # Only the rings and the video: the HUD and the arena's orange edges (near the red disc's
        # hue) are hidden; the rings are drawn as every other part of the overlay is.
        await page.add_style_tag(content=".hud, .touch, .mute { visibility: hidden; }")
        await page.evaluate(
            "() => { const w = arenaPlayer.player.view.world;"
            " w.edges.visible = false; w.obstacles.visible = false; }"
        )
        # The page's own 20 Hz input stops when the window loses focus; drive through its socket.
        await page.evaluate("window.dispatchEvent(new Event('blur'))")
        yield page
        await context.close()
    finally:
        if stay is not None:
            stay.cancel()
        await other.close()
        await operator.close()


async def _stay_connected(browser: Browser) -> None:
    """Connect `browser` to /game again whenever its last connection there closed."""
    while True:
        if not any(client.connected for client in browser.clients):
            browser.clients = [c for c in browser.clients if c.connected]
            with contextlib.suppress(socketio.exceptions.ConnectionError, OSError):
                await browser.connect("/game")  # else again after the pause
        await asyncio.sleep(0.25)


async def drive(page: Any, left: float, right: float) -> None:
    """Drive the robot through the page's socket at 20 Hz (0, 0: stop)."""
    await page.evaluate(
        "([l, r]) => { clearInterval(window.driving); const drive = () => arenaPlayer.socket"
        ".emit('drive', {left: l, right: r}); drive(); if (l || r) window.driving ="
        " setInterval(drive, 50); }",
        [left, right],
    )


def hold_the_lobby(demo: RunningDemo) -> None:
    """However long a run and however slowly the other player connects on a loaded machine, its
    seat (never ready) is not sent home, so the lobby waits and no game starts."""
    seats = demo.app[SEATS]
    seats.rules = dataclasses.replace(seats.rules, ready_timeout_s=3600.0)
    seats.grace_s = 3600.0


class TickLog:
    """A simulated robot's physics state at every tick (`run()` watches it): its true pose at
    any time as the demo's cameras render it (carried from the tick before along its arc), and
    when its turn changed direction."""

    def __init__(self, robot: Any, turning_above_rad_s: float = 0.05) -> None:
        self.robot = robot
        self.ticks: list[tuple[float, Pose2D, float, float]] = []  # t, pose, v, w
        self.changes: list[float] = []  # tick times at which the sign of the turn changed
        self._above = turning_above_rad_s

    async def run(self) -> None:
        last, sign = None, 0
        model = self.robot.model
        while True:
            state = self.robot.pose_at
            if state is not last:
                t, pose, (left, right) = state
                v, w = body_speeds(left, right, model.wheel_radius_m, model.wheel_distance_m)
                self.ticks.append((t, pose, v, w))
                now = (w > self._above) - (w < -self._above)
                if now != sign:
                    self.changes.append(t)
                    sign = now
                last = state
            await asyncio.sleep(0.004)  # ticks are 50 ms apart

    def pose(self, t: float) -> Pose2D | None:
        """The true pose at t (None before the first tick seen or 0.2 s past the last)."""
        i = bisect.bisect_right(self.ticks, t, key=lambda tick: tick[0]) - 1
        if i < 0 or t - self.ticks[i][0] > 0.2:
            return None
        t0, pose, v, w = self.ticks[i]
        return move(pose, v, w, t - t0)

    def turn_rate(self, t: float) -> float | None:
        """The true turn rate at t (rad/s; None where `pose` has none)."""
        i = bisect.bisect_right(self.ticks, t, key=lambda tick: tick[0]) - 1
        return None if i < 0 or t - self.ticks[i][0] > 0.2 else self.ticks[i][3]

    def steady(self, t: float, margin_s: float) -> bool:
        """Whether no change of the turn's direction happened within `margin_s` of t."""
        return all(abs(t - c) > margin_s for c in self.changes)
