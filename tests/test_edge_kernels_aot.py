"""The edge fit's kernels: the ahead-of-time build gives the JIT's results to the last bit, and
a process that has the build never imports numba."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import cv2
import numpy as np
import pytest

from arena.vision import edge_kernels, edges
from arena.vision.edge_kernels_aot import build

REPO = Path(__file__).resolve().parent.parent


def _frame_and_quads(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A noisy blurred frame of dark squares on white and each square's corners, a little off
    (what the detector hands the refinement)."""
    rng = np.random.default_rng(seed)
    image = np.full((480, 640), 235, np.uint8)
    quads = []
    for x, y, side, angle in ((60, 60, 70, 5.0), (300, 80, 110, -20.0), (200, 300, 48, 40.0)):
        rect = ((x + side / 2, y + side / 2), (side, side), angle)
        corners = cv2.boxPoints(rect)
        cv2.fillConvexPoly(image, np.round(corners * 16).astype(np.int32), 20, cv2.LINE_AA, 4)
        quads.append(corners + rng.normal(0, 0.8, corners.shape))
    image = cv2.GaussianBlur(image, (5, 5), 1.2)
    noisy = image + rng.normal(0, 4, image.shape)
    return np.clip(noisy, 0, 255).astype(np.uint8), np.array(quads, np.float64)


def _results(kernels: ModuleType, seed: int) -> list[np.ndarray]:
    """Every output of the three kernels on one frame, as refine_by_edges calls them."""
    gray, quads = _frame_and_quads(seed)
    reach, frac = np.array([4.0, 6.5, 2.5]), np.linspace(0.14, 0.86, 40)
    map_x, map_y = kernels.profile_maps(quads, reach, 13, frac)
    profiles = cv2.remap(gray, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    points, ok = kernels.edge_points(profiles, quads, reach, 13, frac)
    return [map_x, map_y, points, ok, *kernels.fit_lines(points, ok)]


def _assert_same(built: ModuleType) -> None:
    for seed in range(5):
        jit, aot = _results(edge_kernels, seed), _results(built, seed)
        assert jit[3].sum() > 200  # edge points were found: the comparison has content
        for a, b in zip(jit, aot, strict=True):
            assert a.dtype == b.dtype
            np.testing.assert_array_equal(a, b)


def test_loaded_kernels_match_the_jit() -> None:
    """Whatever edges loaded (the build of `make setup`, or the JIT itself) computes what the
    JIT does."""
    _assert_same(edges.KERNELS)


@pytest.mark.slow
def test_ahead_of_time_build_matches_the_jit_bit_for_bit(tmp_path: Path) -> None:
    """A fresh build (about 15 s of CPU) loads without numba and gives identical arrays."""
    path = build(tmp_path, "_edge_kernels_under_test")
    spec = importlib.util.spec_from_file_location("_edge_kernels_under_test", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    _assert_same(module)
    probe = (
        "import sys; sys.path.insert(0, sys.argv[1]); import _edge_kernels_under_test;"
        " print('numba' in sys.modules, 'llvmlite' in sys.modules)"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe, str(tmp_path)], capture_output=True, text=True, check=True
    )
    assert done.stdout.split() == ["False", "False"]


def test_the_build_of_the_current_source_is_loaded_when_there_is_one() -> None:
    """arena.vision.edges loads the build named after edge_kernels.py's source, else the JIT."""
    name = edges.aot_module_name()
    built = list(Path(edges.__file__).parent.glob(f"{name}.*"))
    expected = f"arena.vision.{name}" if built else "arena.vision.edge_kernels"
    assert edges.KERNELS.__name__ == expected
