"""Uniform horizontal grid over the obstacles of one or many worlds (the spatial index).

Each obstacle is filed under every x-y cell its bounding box (inflated by a
margin) overlaps. A query box visits only the cells it overlaps, so the cost of
a radar scan or clearance query depends on the local obstacle density, not on
the total number of obstacles. The grid is stored compressed (CSR): cell ``c``
holds ``items[start[c]:start[c + 1]]``. Several worlds share one grid, each
with its own block of cells, which is how a batch of environments with
different fields is queried in one call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class UniformGrid:
    """CSR uniform grid. Cell size in metres; one origin and shape per world."""

    cell_size: float
    origin: np.ndarray  # (W, 2) lower corner of each world's grid, m
    shape: np.ndarray  # (W, 2) cells along x and y per world
    offset: np.ndarray  # (W,) first global cell id of each world
    start: np.ndarray  # (n_cells + 1,) CSR row starts
    items: np.ndarray  # (n_entries,) obstacle ids
    n_obstacles: int

    @staticmethod
    def build(
        owner: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        n_worlds: int,
        cell_size: float,
        world_lo: np.ndarray,
        world_hi: np.ndarray,
    ) -> "UniformGrid":
        """File obstacles with x-y boxes [lo, hi] (N, 2) belonging to worlds ``owner`` (N,).

        ``world_lo``/``world_hi`` (W, 2) bound each world's grid (boxes beyond are clamped in).
        """
        origin = np.asarray(world_lo, dtype=float)
        shape = np.maximum(np.ceil((np.asarray(world_hi) - origin) / cell_size).astype(np.int64), 1)
        offset = np.concatenate([[0], np.cumsum(shape[:, 0] * shape[:, 1])]).astype(np.int64)
        n_cells = int(offset[-1])
        n = len(owner)
        if n == 0:
            return UniformGrid(
                cell_size, origin, shape, offset[:-1], np.zeros(n_cells + 1, np.int64), np.zeros(0, np.int64), 0
            )
        o = origin[owner]
        s = shape[owner]
        i0 = np.clip(np.floor((lo - o) / cell_size).astype(np.int64), 0, s - 1)
        i1 = np.clip(np.floor((hi - o) / cell_size).astype(np.int64), 0, s - 1)
        cells, ids = _expand_boxes(i0, i1, s, offset[:-1][owner])
        obstacle_ids = np.arange(n, dtype=np.int64)[ids]
        order = np.argsort(cells, kind="stable")
        counts = np.bincount(cells, minlength=n_cells)
        start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        return UniformGrid(cell_size, origin, shape, offset[:-1], start, obstacle_ids[order], n)

    def candidates(self, world: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unique (query index, obstacle id) pairs for query boxes [lo, hi] (M, 2) in worlds ``world`` (M,).

        Pairs are sorted by query index. An obstacle is returned when it shares a
        cell with the query box; callers test the exact geometry.
        """
        if self.n_obstacles == 0 or len(world) == 0:
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty
        if len(world) == 1 and np.isfinite(lo).all() and np.isfinite(hi).all():
            return self._candidates_one(int(world[0]), lo[0], hi[0])
        o = self.origin[world]
        s = self.shape[world]
        f0 = np.floor((lo - o) / self.cell_size).astype(np.int64)
        f1 = np.floor((hi - o) / self.cell_size).astype(np.int64)
        valid = np.all((f1 >= 0) & (f0 < s), axis=1)
        i0 = np.clip(f0, 0, s - 1)
        i1 = np.clip(f1, 0, s - 1)
        i1 = np.where(valid[:, None], i1, i0 - 1)  # empty range for boxes off the grid
        cells, query = _expand_boxes(i0, i1, s, self.offset[world])
        counts = self.start[cells + 1] - self.start[cells]
        total = int(counts.sum())
        if total == 0:
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty
        q = np.repeat(query, counts)
        first = np.repeat(self.start[cells], counts)
        run_start = np.repeat(np.cumsum(counts) - counts, counts)
        ids = self.items[first + np.arange(total) - run_start]
        key = np.unique(q * self.n_obstacles + ids)
        return key // self.n_obstacles, key % self.n_obstacles

    def _candidates_one(self, world: int, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`candidates` for one query box: the same pairs, with a few slices of the CSR rows."""
        ox, oy = self.origin[world]
        nx, ny = int(self.shape[world, 0]), int(self.shape[world, 1])
        cs = self.cell_size
        f0x, f0y = math.floor((lo[0] - ox) / cs), math.floor((lo[1] - oy) / cs)
        f1x, f1y = math.floor((hi[0] - ox) / cs), math.floor((hi[1] - oy) / cs)
        empty = np.zeros(0, dtype=np.int64)
        if f1x < 0 or f1y < 0 or f0x >= nx or f0y >= ny:
            return empty, empty
        i0x, i1x = max(f0x, 0), min(f1x, nx - 1)
        i0y, i1y = max(f0y, 0), min(f1y, ny - 1)
        if i1x < i0x or i1y < i0y:
            return empty, empty
        base = int(self.offset[world])
        start, items = self.start, self.items
        # the cells of one x column are consecutive ids: one slice of the items per column
        rows = [
            items[start[c] : start[c + i1y - i0y + 1]]
            for c in range(base + i0x * ny + i0y, base + i1x * ny + i0y + 1, ny)
        ]
        ids = np.unique(np.concatenate(rows)) if len(rows) > 1 else np.unique(rows[0])
        return np.zeros(len(ids), dtype=np.int64), ids


def _expand_boxes(
    i0: np.ndarray, i1: np.ndarray, shape: np.ndarray, offset: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Global cell ids covered by integer boxes [i0, i1] (inclusive), and the box index of each."""
    nx = np.maximum(i1[:, 0] - i0[:, 0] + 1, 0)
    ny = np.maximum(i1[:, 1] - i0[:, 1] + 1, 0)
    per_box = nx * ny
    total = int(per_box.sum())
    box = np.repeat(np.arange(len(i0)), per_box)
    local = np.arange(total) - np.repeat(np.cumsum(per_box) - per_box, per_box)
    ny_b = ny[box]
    cx = i0[box, 0] + local // np.maximum(ny_b, 1)
    cy = i0[box, 1] + local % np.maximum(ny_b, 1)
    return offset[box] + cx * shape[box, 1] + cy, box
