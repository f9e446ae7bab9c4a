"""Marker corners from straight-line fits to the four outer edges (subpixel, noise-averaging).

cornerSubPix looks at a small window around each corner; on a noisy, blurred frame that leaves
0.1–0.3 px of error per corner. Here each side's outer edge is measured at many points along it,
a line is fitted to each side and the corners are the intersections of adjacent lines, so the
noise of hundreds of pixels is averaged. All markers of a frame are sampled with one
`cv2.remap` call; the profile maps, edge offsets and line fits are numba loops
(arena.vision.edge_kernels), compiled ahead of time when `make setup` built them
(arena.vision.edge_kernels_aot), else by numba's JIT at their first use.
"""

from __future__ import annotations

import hashlib
import importlib
from pathlib import Path
from types import ModuleType

import cv2
import numpy as np

SAMPLES = 40  # points along each side (noise averages over them)
_SPAN = (0.14, 0.86)  # the part of a side used (away from the corners)
_MAX_STEP = 0.5  # px between profile samples across the edge, at most
# Below this cell size the profile cannot reach the flat black and white levels on both sides
# of a real (blurred) edge, and the area method loses to cornerSubPix: such quads are kept.
MIN_CELL_PX = 6.0


def cpu_features() -> str:
    """This machine's CPU features as the kernel reports them ("" where it does not): the build
    is compiled for them, so a checkout moved to another CPU falls back to the JIT."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as cpuinfo:
            for line in cpuinfo:
                if line.startswith(("flags", "Features")):  # x86, ARM
                    return line.partition(":")[2].strip()
    except OSError:
        pass
    return ""


def aot_module_name() -> str:
    """The name of the ahead-of-time build of edge_kernels.py's current source for this CPU."""
    source = Path(__file__).with_name("edge_kernels.py").read_bytes()
    digest = hashlib.sha256(source + cpu_features().encode()).hexdigest()
    return f"_edge_kernels_{digest[:16]}"


def _load_kernels() -> ModuleType:
    """The ahead-of-time build when there is one of the current source, else the JIT's
    (arena.vision.edge_kernels: importing numba and loading them costs about 1.3 s of CPU)."""
    try:
        return importlib.import_module(f"{__package__}.{aot_module_name()}")
    except ImportError:
        return importlib.import_module(f"{__package__}.edge_kernels")


KERNELS = _load_kernels()


def warm_up() -> None:
    """Load the kernels (and with the JIT compile them or load them from numba's cache) for the
    argument types used, ahead of a camera's first frame."""
    quad = np.array([[[1.0, 1.0], [6.0, 1.0], [6.0, 6.0], [1.0, 6.0]]])
    reach, frac = np.array([2.5]), np.linspace(0.2, 0.8, 4)
    map_x, _ = KERNELS.profile_maps(quad, reach, 5, frac)
    points, ok = KERNELS.edge_points(np.zeros(map_x.shape, np.uint8), quad, reach, 5, frac)
    KERNELS.fit_lines(points, ok)


def refine_by_edges(
    gray: np.ndarray, quads: np.ndarray, cells: int, samples: int = SAMPLES
) -> np.ndarray:
    """Refined (M, 4, 2) corners for (M, 4, 2) quads (TL, TR, BR, BL) of `cells`-cell markers.

    A quad whose fit fails, whose cells are under MIN_CELL_PX or whose corner would move by more
    than 3/4 of a cell (the profiles reach 0.7 cell) keeps its input.
    """
    return fit_edges(gray, quads, cells, samples)[0]


def fit_edges(
    gray: np.ndarray, quads: np.ndarray, cells: int, samples: int = SAMPLES
) -> tuple[np.ndarray, np.ndarray]:
    """refine_by_edges' corners and, per quad, whether its four lines were fitted."""
    quads = np.ascontiguousarray(quads, dtype=np.float64).reshape(-1, 4, 2)
    out = quads.copy()
    if len(quads) == 0:
        return out, np.zeros(0, bool)
    sides = np.linalg.norm(quads - np.roll(quads, -1, axis=1), axis=2)  # (M, 4)
    cell = sides.mean(axis=1) / cells  # (M,)
    # Profile half-length: inside the one-cell black border, never reaching the data bits.
    reach = np.clip(0.7 * cell, 2.5, 12.0)
    half_count = int(np.ceil(reach.max() / _MAX_STEP))  # every marker gets the same count
    frac = np.linspace(*_SPAN, samples)
    map_x, map_y = KERNELS.profile_maps(quads, reach, half_count, frac)
    # One remap of a (M*4*S, K) map (remap wants each side < 32767)
    profiles = cv2.remap(gray, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    points, ok = KERNELS.edge_points(profiles, quads, reach, half_count, frac)
    centre, line_dir, fitted = KERNELS.fit_lines(points, ok)
    new = _intersect(centre[:, [3, 0, 1, 2]], line_dir[:, [3, 0, 1, 2]], centre, line_dir)
    good = fitted.all(axis=1) & np.all(np.isfinite(new), axis=(1, 2))
    moved = np.max(
        np.linalg.norm(np.where(good[:, None, None], new, quads) - quads, axis=2), axis=1
    )
    good &= (cell >= MIN_CELL_PX) & (moved < 0.75 * cell)
    out[good] = new[good]
    return out, good


def _intersect(p: np.ndarray, u: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Intersections of lines (p + s u) and (q + t v), elementwise; NaN where parallel."""
    det = u[..., 0] * -v[..., 1] + u[..., 1] * v[..., 0]
    rhs = q - p
    with np.errstate(invalid="ignore", divide="ignore"):
        s = (rhs[..., 0] * -v[..., 1] + rhs[..., 1] * v[..., 0]) / det
    s = np.where(np.abs(det) < 1e-9, np.nan, s)
    return p + s[..., None] * u
