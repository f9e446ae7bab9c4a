"""The player view in real Chromium (software WebGL) over the simulator's first-person frames:
the undistorted video and the overlay drawn through the robot's camera put a painted floor
landmark at the same pixel, standing and while turning (read back from screenshots)."""

from __future__ import annotations

import base64
from collections.abc import AsyncIterator

import cv2
import numpy as np
import pytest
import pytest_asyncio
from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.http.static import setup_static
from arena.model.types import Pose2D
from arena.sim.fpv.floor import FloorTexture
from arena.sim.fpv.renderer import FpvRenderer
from arena.sim.fpv.world import DEFAULT_INTRINSICS, DEFAULT_MOUNT, DEMO_LANDMARKS, DEMO_WORLD
from tests.fpv_kit import centroid, colour_mask, disc, expected_centroid, near, view_intrinsics

pytestmark = pytest.mark.browser

VIEW_W, VIEW_H = 960, 540
TOLERANCE_PX = 3.0
MARKER_RADIUS_M = 0.04  # the painted discs are 0.08 m across
# The page is told the mount as arena.toml has it: DEFAULT_MOUNT is camera_offset_m
# {forward 0.075, right -0.05, up -0.055} on a robot whose marker is 0.10 m high.
OFFSET = {"forward": 0.075, "right": -0.05, "up": -0.055}
MARKER_HEIGHT_M = 0.10
# The painted discs: a thin cross seen from 4.5 cm above the floor is a line or two of pixels,
# whose colour mask is too ragged for a sub-3-pixel centroid.
DISCS = [lm for lm in DEMO_LANDMARKS if lm.shape == "disc"]


VIEW = view_intrinsics(DEFAULT_INTRINSICS, VIEW_W, VIEW_H)


def expected(outlines: list[np.ndarray], pose: Pose2D) -> np.ndarray | None:
    return expected_centroid(outlines, pose, DEFAULT_MOUNT, VIEW)


@pytest.fixture(scope="module")
def renderer() -> FpvRenderer:
    return FpvRenderer(FloorTexture(DEMO_WORLD), DEFAULT_INTRINSICS, DEFAULT_MOUNT)


@pytest_asyncio.fixture
async def harness(browser_page, request) -> AsyncIterator:
    """The harness page at 960x540 with the simulator's robot camera; page errors fail the test.

    Indirect parameter: the JPEG decoder (`auto`: WebCodecs' ImageDecoder here; `bitmap`)."""
    decoder = getattr(request, "param", "auto")
    app = web.Application()
    setup_static(app)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    page = browser_page
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    await page.set_viewport_size({"width": VIEW_W, "height": VIEW_H})
    await page.goto(str(server.make_url(f"/static/play/harness.html?adaptive=0&decoder={decoder}")))
    await page.wait_for_function("document.body.dataset.ready === 'true'")
    camera = {
        "intrinsics": DEFAULT_INTRINSICS.message(),
        "offset": OFFSET,
        "baseHeight": MARKER_HEIGHT_M,
    }
    await page.evaluate("camera => harness.setup(camera)", camera)
    await page.evaluate("m => harness.markers(m)", [[lm.x, lm.y, MARKER_RADIUS_M] for lm in DISCS])
    try:
        yield page
    finally:
        await server.close()
        assert errors == []


async def screenshot(page, overlay: bool) -> np.ndarray:
    await page.evaluate("visible => harness.overlay(visible)", overlay)
    await page.evaluate("harness.frames(3)")
    png = await page.screenshot()
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)


async def check_registration(page, renderer: FpvRenderer, pose: Pose2D) -> list[np.ndarray]:
    """Show the robot camera's frame at `pose`; every landmark in view is where it belongs."""
    jpeg = base64.b64encode(renderer.jpeg(pose)).decode()
    stamped = {"x": pose.x, "y": pose.y, "yaw": pose.yaw}
    await page.evaluate("([jpeg, pose]) => harness.frame(jpeg, pose)", [jpeg, stamped])
    video = await screenshot(page, overlay=False)
    drawn = await screenshot(page, overlay=True)
    overlay_only = np.abs(drawn.astype(int) - video.astype(int)).max(axis=2) > 40
    found = []
    for landmark in DISCS:
        want = expected(landmark.outlines(256), pose)
        if want is None:
            continue
        painted = centroid(colour_mask(video, landmark.colour) & near(want, 120, (VIEW_H, VIEW_W)))
        assert np.linalg.norm(painted - want) <= TOLERANCE_PX, (landmark.name, painted, want)
        marker_want = expected(disc(landmark.x, landmark.y, MARKER_RADIUS_M), pose)
        marker = centroid(overlay_only & near(marker_want, 60, (VIEW_H, VIEW_W)))
        assert np.linalg.norm(marker - marker_want) <= TOLERANCE_PX, (landmark.name, marker)
        assert np.linalg.norm(marker - painted) <= TOLERANCE_PX, (landmark.name, marker, painted)
        found.append(want)
    assert len(found) >= 1, f"no landmark wholly in view from {pose}"
    return found


@pytest.mark.parametrize("harness", ["auto", "bitmap"], indirect=True)
async def test_overlay_lands_on_painted_landmarks_standing(harness, renderer) -> None:
    found = []
    # Landmarks near the left and right edges, where the lens bends most, and one close by.
    poses = (Pose2D(0.05, 0, 0.3), Pose2D(-0.5, -0.45, 0), Pose2D(0.3, 0, 0), Pose2D(0.05, 0, -0.3))
    for pose in poses:
        found += await check_registration(harness, renderer, pose)
    xs, ys = [p[0] for p in found], [p[1] for p in found]
    assert min(xs) < 300 and max(xs) > 700 and max(ys) > 420, found


async def test_overlay_follows_the_stamped_pose_while_turning(harness, renderer) -> None:
    # Frames of a robot turning on the spot, each drawn with the pose stamped on it.
    tracks = []
    for yaw in np.linspace(-0.3, 0.3, 7):
        tracks.append(await check_registration(harness, renderer, Pose2D(0.05, 0.0, float(yaw))))
    # Turning left moves the disc to the right of the view, by some 600 pixels in all.
    xs = [found[0][0] for found in tracks]
    assert xs == sorted(xs) and xs[-1] - xs[0] > 500, xs


async def test_a_corrupt_frame_is_counted_and_the_last_good_one_stays(harness, renderer) -> None:
    pose = Pose2D(0.05, 0.0, 0.0)
    await check_registration(harness, renderer, pose)
    garbage = base64.b64encode(b"\xff\xd8 not a jpeg \xff\xd9").decode()
    ok = await harness.evaluate(
        "([bytes, pose]) => harness.view.pushFrame(Uint8Array.from(atob(bytes), c => c.charCodeAt(0)), pose)",
        [garbage, {"x": 9.0, "y": 9.0, "yaw": 1.0}],
    )
    assert ok is False
    assert (await harness.evaluate("harness.stats()"))["bad_frames"] == 1
    # Still the good frame with its own pose: the overlay did not jump to the bad frame's pose.
    assert await harness.evaluate("harness.view.pose.x") == pose.x
    await check_registration(harness, renderer, pose)


async def test_the_page_is_cross_origin_isolated(harness) -> None:
    """Isolation (the page's headers) gives the clock that the frame pacing and the latency
    figures measure with 5 us steps instead of 100 us ones."""
    assert await harness.evaluate("self.crossOriginIsolated") is True


# Zombies in front of the robot keep the view rendering between video frames, on the pacer's
# interval (held at two refreshes of a 60 Hz display); `view.decoding` stands in for a decode in
# flight. The test drives the time: the view's own animation-frame loop is stopped and its frames
# are stepped (`clock.step()`: one refresh later), and the wait's timer is one the test fires
# (`clock.fire()`), so a starved browser changes how long the test takes, never what it sees.
_STEPPED = """async () => {
  const v = harness.view;
  v.stop();
  harness.game({ zombies: [{ id: 1, kind: 'walker', state: 'walk', x: 0.5, y: 0, yaw: Math.PI }] });
  const refresh = 1000 / 60;
  Object.assign(v.pacer, {
    interval: 2, holdUntil: Infinity, trial: false, refreshMs: refresh, windowMs: Infinity,
  });
  const timers = new Map();
  let id = 0;
  v.timers = {
    set: (fn, ms) => (timers.set((id += 1), { fn, ms }), id),
    clear: (timer) => timers.delete(timer),
  };
  let now = (v.pacer.lastTick ?? performance.now()) + refresh;
  const clock = {
    refresh,
    timers,
    step: () => v.frame((now += refresh)),
    fire: () => {
      const due = [...timers.values()];
      timers.clear();
      for (const t of due) t.fn();
    },
    // Step until a render waits for the decode in flight (the second refresh after a render).
    untilWaiting: () => {
      for (let i = 0; i < 4 && !v.waiting; i += 1) clock.step();
      return v.waiting !== null;
    },
    last: () => v.stats.frameMs.values[(v.stats.frameMs.n - 1) % 4096],
  };
  window.clock = clock;
  const settle = v.stats.frameMs.n;
  while (v.stats.frameMs.n < settle + 3) clock.step();
}"""


async def test_a_render_due_during_a_decode_waits_for_that_frame(harness, renderer) -> None:
    """Drawn at once, the due render would be followed by the frame's own one refresh later:
    it waits, and the one render draws the new frame, two refreshes after the last."""
    await harness.evaluate(_STEPPED)
    jpeg = base64.b64encode(renderer.jpeg(Pose2D(-0.5, -0.4, 0.0))).decode()
    result = await harness.evaluate(
        """async (jpeg) => {
          const v = harness.view;
          v.decoding += 1;
          if (!clock.untilWaiting()) return { waited: false };
          const waitingSince = v.stats.frameMs.n;
          const timers = [...clock.timers.values()].map((t) => t.ms);
          v.decoding -= 1;
          await harness.frame(jpeg, { x: -0.5, y: -0.4, yaw: 0 }); // its decode takes what it takes
          return { waited: true, waitingSince, timers, n: v.stats.frameMs.n, last: clock.last(),
                   left: clock.timers.size, pose: v.pose, waiting: v.waiting !== null,
                   decodeWait: v.pacer.decodeWait, refresh: clock.refresh };
        }""",
        jpeg,
    )
    assert result["waited"], "a render came due during a decode and did not wait"
    # The wait is timed to a share of the refresh; the frame's decode ended it, timer cleared.
    assert result["timers"] == [pytest.approx(result["decodeWait"] * result["refresh"])]
    assert result["left"] == 0 and not result["waiting"], result
    assert result["n"] == result["waitingSince"] + 1  # one render, and it drew the new frame
    assert result["pose"] == {"x": -0.5, "y": -0.4, "yaw": 0}
    assert result["last"] == pytest.approx(2 * result["refresh"]), result  # in the due refresh


async def test_a_render_waiting_for_a_decode_that_does_not_come_is_drawn_in_its_refresh(
    harness,
) -> None:
    await harness.evaluate(_STEPPED)
    result = await harness.evaluate(
        """async () => {
          const v = harness.view;
          v.decoding += 1; // a decode that outlasts the wait
          if (!clock.untilWaiting()) return { waited: false };
          const n = v.stats.frameMs.n;
          clock.fire(); // the wait's timer
          const byTimer = { renders: v.stats.frameMs.n - n, waiting: v.waiting !== null,
                            last: clock.last() };
          // Without its timer, the next animation frame draws the waiting render.
          clock.step();
          if (!clock.untilWaiting()) return { waited: false };
          const m = v.stats.frameMs.n;
          clock.step();
          const byFrame = { renders: v.stats.frameMs.n - m, waiting: v.waiting !== null,
                            last: clock.last(), timers: clock.timers.size };
          v.decoding -= 1;
          return { waited: true, byTimer, byFrame, refresh: clock.refresh };
        }"""
    )
    assert result["waited"], result
    refresh = result["refresh"]
    for drawn in (result["byTimer"], result["byFrame"]):
        assert drawn["renders"] == 1 and not drawn["waiting"], result
        assert drawn["last"] == pytest.approx(2 * refresh), result  # with the time it came due
    assert result["byFrame"]["timers"] == 0, result  # the timer drawn past was cleared
