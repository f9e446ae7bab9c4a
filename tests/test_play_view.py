"""The player view in real Chromium (software WebGL): the undistorted video and the overlay drawn
through the robot's camera land on the same floor points, standing and while turning."""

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
from tests import fpv_kit as fpv

pytestmark = pytest.mark.browser

VIEW_W, VIEW_H = 960, 540
TOLERANCE_PX = 3.0


@pytest_asyncio.fixture
async def harness(browser_page) -> AsyncIterator:
    """The harness page at 960x540, set up with the test camera; page errors fail the test."""
    app = web.Application()
    setup_static(app)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    page = browser_page
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    await page.set_viewport_size({"width": VIEW_W, "height": VIEW_H})
    await page.goto(str(server.make_url("/static/play/harness.html")))
    await page.wait_for_function("document.body.dataset.ready === 'true'")
    camera = {"intrinsics": fpv.intrinsics(), "offset": fpv.OFFSET, "baseHeight": fpv.BASE_HEIGHT}
    await page.evaluate("camera => harness.setup(camera)", camera)
    try:
        yield page
    finally:
        await server.close()
        assert errors == []


async def show(page, robot: fpv.RobotPose, landmarks: list[tuple[float, float]]) -> None:
    jpeg = base64.b64encode(fpv.render_jpeg(robot, landmarks, side=0.08)).decode()
    pose = {"x": robot.x, "y": robot.y, "yaw": robot.yaw}
    await page.evaluate("([jpeg, pose]) => harness.frame(jpeg, pose)", [jpeg, pose])


async def screenshot(page, overlay: bool) -> np.ndarray:
    await page.evaluate("visible => harness.overlay(visible)", overlay)
    await page.evaluate("harness.frames(3)")
    png = await page.screenshot()
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)


def centroid(mask: np.ndarray, near: np.ndarray, radius: int = 25) -> np.ndarray | None:
    """The centroid of the mask's pixels in a window around `near`, or None if there are none."""
    ys, xs = np.nonzero(mask)
    inside = (np.abs(xs - near[0]) <= radius) & (np.abs(ys - near[1]) <= radius)
    if inside.sum() < 5:
        return None
    return np.array([xs[inside].mean(), ys[inside].mean()])


async def check_registration(page, robot: fpv.RobotPose, landmarks: list[tuple[float, float]]):
    await page.evaluate("m => harness.markers(m)", [[x, y, 0.009] for x, y in landmarks])
    await show(page, robot, landmarks)
    video = await screenshot(page, overlay=False)
    drawn = await screenshot(page, overlay=True)
    expected = fpv.project(
        [[x, y, 0.0] for x, y in landmarks], robot, fpv.view_matrix(VIEW_W, VIEW_H)
    )
    dark = cv2.cvtColor(video, cv2.COLOR_BGR2GRAY) < 40
    b, g, r = (drawn[..., i].astype(int) for i in range(3))
    magenta = (r > 200) & (b > 200) & (g < 90)
    in_view = (
        (expected[:, 0] > 30) & (expected[:, 0] < VIEW_W - 30) & (expected[:, 1] < VIEW_H - 20)
    )
    assert in_view.sum() >= 2, expected
    for point, want in zip(np.array(landmarks)[in_view], expected[in_view], strict=True):
        painted = centroid(dark, want)
        marker = centroid(magenta, want)
        assert painted is not None, f"landmark {point} not found in the video near {want}"
        assert marker is not None, f"overlay marker {point} not drawn near {want}"
        assert np.linalg.norm(painted - want) <= TOLERANCE_PX, (point, painted, want)
        assert np.linalg.norm(marker - want) <= TOLERANCE_PX, (point, marker, want)
        assert np.linalg.norm(marker - painted) <= TOLERANCE_PX, (point, marker, painted)
    return expected


async def test_overlay_lands_on_painted_landmarks_standing(harness) -> None:
    robot = fpv.RobotPose(0.2, -0.1, 0.3)
    # Ahead, near the left edge (strong distortion) and near the bottom right.
    landmarks = [(0.7, 0.05), (0.55, 0.25), (0.75, -0.12)]
    expected = await check_registration(harness, robot, landmarks)
    # The points really spread over the view, off-centre where the lens bends most.
    assert expected[:, 0].min() < 150 and expected[:, 0].max() > 850


async def test_overlay_follows_the_stamped_pose_while_turning(harness) -> None:
    landmarks = [(0.65, 0.25), (0.5, -0.05), (0.55, 0.45), (0.6, 0.7), (0.8, 0.02)]
    seen = []
    for yaw in (-0.2, 0.05, 0.3, 0.55):
        seen.append(await check_registration(harness, fpv.RobotPose(0.1, 0.1, yaw), landmarks))
    # Turning left moves the landmarks to the right of the view.
    assert seen[-1][0][0] - seen[0][0][0] > 200
