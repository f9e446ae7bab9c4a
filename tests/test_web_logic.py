"""The browser client's pure page logic (web/test/*.test.js) under Node's built-in test runner."""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess

import numpy as np
import pytest

from arena.model.fpv import CameraMount, camera_centre, project_world_points, world_to_camera
from arena.model.types import Pose2D
from arena.sim.fpv.world import DEFAULT_INTRINSICS
from tests.conftest import REPO


def node_path() -> str:
    """Node, which `make test` requires; fail saying so when it is missing."""
    node = shutil.which("node")
    if node is None:
        pytest.fail("node not found: install Node 20+ (see README, `make test`)")
    return node


def test_node_unit_tests_pass() -> None:
    result = subprocess.run(
        [node_path(), "--test", "--test-reporter=tap", "web/test/"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stdout[-6000:] + result.stderr[-2000:]
    # Guard against a vacuous pass: the runner found and ran the tests.
    passed = re.search(r"^# pass (\d+)$", result.stdout, re.MULTILINE)
    assert passed is not None and int(passed.group(1)) >= 10, result.stdout[-2000:]


def test_page_camera_matches_the_server_camera_model() -> None:
    """web/play/camera.js and arena/model/fpv.py project world points to the same pixels."""
    rng = np.random.default_rng(11)
    intr = DEFAULT_INTRINSICS
    cases = []
    for _ in range(50):
        pose = Pose2D(*rng.uniform(-1, 1, 2), float(rng.uniform(-math.pi, math.pi)))
        offset = dict(zip(("forward", "right", "up"), rng.uniform(-0.08, 0.08, 3), strict=True))
        pitch, marker_height = float(rng.uniform(-0.3, 0.3)), float(rng.uniform(0.05, 0.15))
        mount = CameraMount.on_robot(**offset, marker_height_m=marker_height, pitch=pitch)
        centre = camera_centre(pose, mount)
        ahead = (
            world_to_camera(pose, mount)
            .inverse()
            .apply(np.column_stack([rng.uniform(-0.3, 0.3, (4, 2)), rng.uniform(0.3, 2.0, 4)]))
        )
        pixels = project_world_points(ahead, pose, mount, intr)
        cases.append({
            "robot": {"x": pose.x, "y": pose.y, "yaw": pose.yaw},
            "offset": {**offset, "pitch": pitch}, "baseHeight": marker_height,
            "points": ahead.tolist(), "expected": pixels.tolist(), "centre": centre.tolist(),
        })  # fmt: skip
    script = """
      import { cameraPose, projectPoint } from './web/play/camera.js';
      const { cases, intr } = JSON.parse(process.argv[1]);
      const out = cases.map((c) => {
        const pose = cameraPose(c.robot, c.offset, c.baseHeight);
        return { centre: pose.position, pixels: c.points.map((p) => projectPoint(p, pose, intr, intr.dist)) };
      });
      console.log(JSON.stringify(out));
    """
    payload = json.dumps({"cases": cases, "intr": intr.message()})
    result = subprocess.run(
        [node_path(), "--input-type=module", "-e", script, payload],
        cwd=REPO, capture_output=True, text=True, timeout=60, check=True,
    )  # fmt: skip
    for case, got in zip(cases, json.loads(result.stdout), strict=True):
        np.testing.assert_allclose(got["centre"], case["centre"], atol=1e-12)
        np.testing.assert_allclose(got["pixels"], case["expected"], atol=1e-6)
