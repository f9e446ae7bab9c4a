"""Navigation grid: free cells around the obstacles, shortest distances, a flow field to targets.

All-pairs shortest paths over the free cells are computed once per arena layout (SciPy's Dijkstra,
8-connected, no cutting corners), so the distance field to the nearest robot is a cheap minimum
over a few rows whenever a robot moves to another cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from arena.game.geometry import Blockers
from arena.game.settings import Bounds, Obstacle

MAX_CELLS = 1600
"""The grid's cell size grows so that a large arena needs at most this many cells."""

Floats = npt.NDArray[np.float64]
Ints = npt.NDArray[np.intp]

# Neighbour offsets (column, row): 4 straight, then 4 diagonal.
_STEPS = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))


@dataclass(frozen=True, eq=False)
class NavGrid:
    """Cells of an arena; `free` cells are those a zombie's centre may pass through."""

    bounds: Bounds
    columns: int
    rows: int
    cell_w: float
    cell_h: float
    grid: Floats  # x_min, y_min, cell_w, cell_h, columns, rows (for the compiled steering)
    centres: Floats  # (free cells, 2) centres of the free cells
    alias: Ints  # (all cells,) -> index of the nearest free cell
    blocked: npt.NDArray[np.bool_]  # (all cells,)
    neighbours: Ints  # (free cells, 8) free neighbour index, or -1
    headings: Floats  # (free cells, 8, 2) unit vector to each neighbour (zero where none)
    distances: npt.NDArray[np.float32]  # (free, free) shortest path lengths (m), inf if cut off

    @property
    def free_count(self) -> int:
        """How many cells a zombie can walk through."""
        return len(self.centres)

    def cells(self, x: Floats, y: Floats) -> Ints:
        """The grid cell (row-major index) of each point; points outside land on the edge."""
        column = ((x - self.bounds.x_min) / self.cell_w).astype(np.intp)
        row = ((y - self.bounds.y_min) / self.cell_h).astype(np.intp)
        np.clip(column, 0, self.columns - 1, out=column)
        np.clip(row, 0, self.rows - 1, out=row)
        return row * self.columns + column

    def free_cells(self, x: Floats, y: Floats) -> Ints:
        """The nearest free cell of each point."""
        return self.alias[self.cells(x, y)]

    def field(self, targets: Ints) -> npt.NDArray[np.float32]:
        """Path length from every free cell to the nearest of `targets` (free cell indices).

        One more entry, inf, at the end: what a missing neighbour (-1) reads.
        """
        field = np.full(self.free_count + 1, np.inf, dtype=np.float32)
        if len(targets):
            self.distances[targets].min(axis=0, out=field[:-1])
        field.setflags(write=False)
        return field


def nav_grid(
    bounds: Bounds, obstacles: tuple[Obstacle, ...], cell_m: float, margin_m: float
) -> NavGrid:
    """The grid for a layout; built once per layout (cached), then shared by every game on it.

    Cells whose centre is within `margin_m` (the largest zombie radius) of an obstacle are blocked.
    """
    return _build(bounds, obstacles, cell_m, round(margin_m, 6))


@lru_cache(maxsize=8)
def _build(
    bounds: Bounds, obstacles: tuple[Obstacle, ...], cell_m: float, margin_m: float
) -> NavGrid:
    """Rasterise the layout, link free neighbours, and solve all-pairs shortest paths."""
    cell_m = max(cell_m, math.sqrt(bounds.width * bounds.height / MAX_CELLS))
    columns = max(1, math.ceil(bounds.width / cell_m - 1e-9))
    rows = max(1, math.ceil(bounds.height / cell_m - 1e-9))
    cell_w, cell_h = bounds.width / columns, bounds.height / rows
    column, row = np.meshgrid(
        np.arange(columns, dtype=np.float64), np.arange(rows, dtype=np.float64)
    )
    cx = bounds.x_min + (column.ravel() + 0.5) * cell_w
    cy = bounds.y_min + (row.ravel() + 0.5) * cell_h
    blocked = Blockers.of(obstacles).inside(cx, cy, margin_m)
    if blocked.all():
        raise ValueError("the obstacles cover the whole arena")
    free_index = np.full(rows * columns, -1, dtype=np.intp)
    free_index[~blocked] = np.arange(int((~blocked).sum()))
    grid = free_index.reshape(rows, columns)

    neighbours = np.full((rows, columns, 8), -1, dtype=np.intp)
    for k, (dc, dr) in enumerate(_STEPS):
        shifted = _shift(grid, dc, dr)
        if dc and dr:  # a diagonal step needs both straight steps free (no cutting corners)
            shifted = np.where((_shift(grid, dc, 0) >= 0) & (_shift(grid, 0, dr) >= 0), shifted, -1)
        neighbours[..., k] = np.where(grid >= 0, shifted, -1)
    neighbours_free = neighbours.reshape(-1, 8)[~blocked]

    lengths = np.array([math.hypot(dc * cell_w, dr * cell_h) for dc, dr in _STEPS])
    source, slot = np.nonzero(neighbours_free >= 0)
    graph = csr_matrix(
        (lengths[slot], (source, neighbours_free[source, slot])),
        shape=(len(neighbours_free), len(neighbours_free)),
    )
    distances = dijkstra(graph, directed=False).astype(np.float32)

    centres = np.column_stack([cx[~blocked], cy[~blocked]])
    alias = free_index.copy()
    if blocked.any():
        gx = cx[blocked, None] - centres[None, :, 0]
        gy = cy[blocked, None] - centres[None, :, 1]
        alias[blocked] = (gx * gx + gy * gy).argmin(axis=1)
    lengths_xy = np.array([(dc * cell_w, dr * cell_h) for dc, dr in _STEPS])
    headings = lengths_xy / np.hypot(lengths_xy[:, 0], lengths_xy[:, 1])[:, None]
    headings = np.where((neighbours_free >= 0)[..., None], headings[None, :, :], 0.0)
    spec = np.array([bounds.x_min, bounds.y_min, cell_w, cell_h, columns, rows], dtype=np.float64)
    for array in (spec, centres, alias, blocked, neighbours_free, headings, distances):
        array.setflags(write=False)
    return NavGrid(
        bounds=bounds,
        columns=columns,
        rows=rows,
        cell_w=cell_w,
        cell_h=cell_h,
        grid=spec,
        centres=centres,
        alias=alias,
        blocked=blocked,
        neighbours=neighbours_free,
        headings=headings,
        distances=distances,
    )


def _shift(grid: Ints, dc: int, dr: int) -> Ints:
    """grid[r + dr, c + dc] at each (r, c), or -1 past the edge."""
    rows, columns = grid.shape
    out = np.full_like(grid, -1)
    src_r = slice(max(dr, 0), rows + min(dr, 0))
    dst_r = slice(max(-dr, 0), rows + min(-dr, 0))
    src_c = slice(max(dc, 0), columns + min(dc, 0))
    dst_c = slice(max(-dc, 0), columns + min(-dc, 0))
    out[dst_r, dst_c] = grid[src_r, src_c]
    return out
