"""The packed world: obstacles as rows of one float table, a bounded uniform grid per field.

Layout (what the compiled kernels of :mod:`radar_avoid_gym.geometry.compiled` read; metres,
world frame):

``obs`` float64 (N, 13)
    ``[kind, p0 .. p7, xlo, ylo, xhi, yhi]`` per obstacle; the last four columns are its x-y
    bounding box. Parameter rows ``p`` by kind (unused entries 0):

    ========  ====  ==========================================
    kind      code  p
    ========  ====  ==========================================
    SPHERE    0     cx, cy, cz, r
    CAPSULE   1     ax, ay, az, bx, by, bz, r
    CYLINDER  2     cx, cy, r, z_min, z_max (vertical)
    BOX       3     cx, cy, cz, hx, hy, hz, cos(yaw), sin(yaw)
    CIRCLE    10    cx, cy, r (2D)
    SEGMENT   11    ax, ay, bx, by, r (2D capsule)
    POLYGON   12    index into ``poly``, vertex count (2D)
    ========  ====  ==========================================

    The 3D rows are the parameter rows of the exact cone module (``cone3d``).
``poly`` float64 (P, 8, 5)
    per 2D polygon edge ``[vx, vy, nx, ny, d]``: vertex, outward normal, half-plane n.x <= d.
``slots`` float64 (S, 9)
    per field ``[obs_base, n_obs, cell_base, item_base, nx, ny, ox, oy, cell]``.
``cells``, ``items`` int64
    each slot's CSR grid: ``nx * ny + 1`` row starts (relative to ``item_base``), obstacle ids
    relative to ``obs_base``.

The grid is bounded: a field's cells are at least ``cell_size`` wide and at most
:data:`MAX_GRID_SIDE` per axis, so a field that spans 1e5 m (or an obstacle of radius 1e20 m)
takes larger cells instead of gigabytes. Extents beyond :data:`MAX_EXTENT` raise ``ValueError``.

:class:`SlotTable` gives each of B vehicles its own slot in one set of arrays: installing a new
field writes that slot only (in place when it fits, else at the end), never restacking the others.
A field object shared by several vehicles is stored once. Moving obstacles (later) can be added
as a small per-slot set checked beside the grid without changing this layout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from . import compiled as C

#: Most grid cells per axis of one field.
MAX_GRID_SIDE = 512
#: Largest x-y extent (m) of a field, obstacles included.
MAX_EXTENT = 1e200

OBS_COLS = C.OBS_COLS
KINDS = (C.SPHERE, C.CAPSULE, C.CYLINDER, C.BOX, C.CIRCLE, C.SEGMENT, C.POLYGON)
SLOT_COLS = C.SLOT_COLS


@dataclass(frozen=True)
class PackedWorld:
    """A public, read-only view of packed obstacles (see the module docstring)."""

    dim: int
    ground: bool
    obs: np.ndarray
    poly: np.ndarray
    slots: np.ndarray
    cells: np.ndarray
    items: np.ndarray

    @property
    def n_slots(self) -> int:
        return len(self.slots)


def empty_poly() -> np.ndarray:
    return np.zeros((0, 8, 5))


def finish_rows(obs: np.ndarray, poly: np.ndarray) -> None:
    """Fill the bounding-box columns of packed rows (in place); unknown kinds raise ValueError."""
    if len(obs):
        kinds = obs[:, 0]
        ok = np.isin(kinds, KINDS)
        if not ok.all():
            raise ValueError(f"unknown obstacle kind(s) {sorted(set(kinds[~ok].tolist()))}; known: {KINDS}")
        C.fill_boxes(obs, poly)


def grid_geometry(lo: np.ndarray, hi: np.ndarray, cell_size: float) -> tuple[float, float, float, int, int]:
    """(ox, oy, cell, nx, ny) of a bounded grid over the x-y box [lo, hi]."""
    ext = np.asarray(hi, dtype=float) - np.asarray(lo, dtype=float)
    if not (np.all(np.isfinite(ext)) and np.all(np.abs(lo) <= MAX_EXTENT) and np.all(np.abs(hi) <= MAX_EXTENT)):
        raise ValueError(
            f"the field spans x-y [{lo.tolist()}, {hi.tolist()}] m, beyond the supported +-{MAX_EXTENT:g} m"
        )
    cell = max(float(cell_size), float(ext.max()) / MAX_GRID_SIDE)
    nx = max(1, min(MAX_GRID_SIDE, int(math.ceil(ext[0] / cell))))
    ny = max(1, min(MAX_GRID_SIDE, int(math.ceil(ext[1] / cell))))
    return float(lo[0]), float(lo[1]), cell, nx, ny


def build_grid(obs: np.ndarray, lo: np.ndarray, hi: np.ndarray, cell_size: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One slot row (9,), CSR ``cells`` and ``items`` for the rows ``obs`` over the box [lo, hi]."""
    ox, oy, cell, nx, ny = grid_geometry(lo, hi, cell_size)
    n = len(obs)
    n_items = int(C.grid_item_count(obs, 0, n, float(nx), float(ny), ox, oy, cell)) if n else 0
    cells = np.zeros(nx * ny + 1, np.int64)
    items = np.zeros(n_items, np.int64)
    if n:
        C.fill_grid(obs, 0, n, float(nx), float(ny), ox, oy, cell, cells, items)
    slot = np.array([0.0, n, 0.0, 0.0, nx, ny, ox, oy, cell])
    return slot, cells, items


class SlotTable:
    """B slots of packed fields in one set of arrays (see the module docstring).

    ``set(i, world)`` installs a :class:`~radar_avoid_gym.geometry.world.World` (one field) in
    slot ``i``: its packed rows and grid are copied there (into the slot's own region when it
    fits and is not shared, else into a new region at the end of the arrays). Regions no slot
    uses any more are reclaimed by a compaction when they outweigh the live ones.
    """

    def __init__(self, n: int, dim: int, ground: bool) -> None:
        self.n, self.dim, self.ground = n, dim, ground
        self.obs = np.zeros((0, OBS_COLS))
        self.poly = empty_poly()
        self.cells = np.zeros(0, np.int64)
        self.items = np.zeros(0, np.int64)
        self.slots = np.zeros((n, SLOT_COLS))
        self.slots[:, 4:6] = 1.0
        self.slots[:, 8] = 1.0
        self.cells = np.zeros(1, np.int64)  # slot rows start pointing at an empty 1-cell grid
        self._used = {"obs": 1 * 0, "poly": 0, "cells": 1, "items": 0}
        # region of each slot: key -> (base, length, capacity) per array; shared by world id
        self._region: list[Optional[dict]] = [None] * n
        self._owner_world: list[Optional[object]] = [None] * n
        self._shared: dict[int, dict] = {}
        self.installs = 0
        self.compactions = 0
        self._live_rows = 0

    def view(self) -> PackedWorld:
        return PackedWorld(self.dim, self.ground, self.obs, self.poly, self.slots, self.cells, self.items)

    # -------------------------------------------------------------- storage
    def _alloc(self, name: str, length: int) -> int:
        arr = getattr(self, name)
        base = self._used[name]
        need = base + length
        if need > len(arr):
            cap = max(need, 2 * len(arr), 16)
            new = np.zeros((cap,) + arr.shape[1:], arr.dtype)
            new[: len(arr)] = arr
            setattr(self, name, new)
        self._used[name] = need
        return base

    def _live(self) -> int:
        """Array rows held by regions in use (kept as a running count)."""
        return self._live_rows

    @staticmethod
    def _rows(region: dict) -> int:
        return region["obs"][2] + region["cells"][2] + region["items"][2]

    def set(self, i: int, world) -> None:
        """Install ``world`` (a single-field World of this table's dim) in slot ``i``."""
        if self._owner_world[i] is world:
            return
        old = self._region[i]
        self._release(i)
        key = id(world)
        region = self._shared.get(key)
        if region is None:
            pw = world.packed
            obs, poly, cells, items = pw.obs, pw.poly, pw.cells, pw.items
            sizes = {"obs": len(obs), "poly": len(poly), "cells": len(cells), "items": len(items)}
            if old is not None and old["refs"] == 0 and all(sizes[k] <= old[k][2] for k in sizes):
                region = {k: (old[k][0], sizes[k], old[k][2]) for k in sizes}  # reuse in place
            else:
                region = {k: (self._alloc(k, sizes[k]), sizes[k], sizes[k]) for k in sizes}
            self._live_rows += self._rows(region)
            region["refs"] = 0
            region["world"] = world
            ob, pb, cb, ib = region["obs"][0], region["poly"][0], region["cells"][0], region["items"][0]
            self.obs[ob:ob + len(obs)] = obs
            if len(poly):
                self.poly[pb:pb + len(poly)] = poly
                rows = self.obs[ob:ob + len(obs)]
                m = rows[:, 0] == C.POLYGON
                rows[m, 1] += pb
            self.cells[cb:cb + len(cells)] = cells
            self.items[ib:ib + len(items)] = items
            region["slot"] = np.array([ob, len(obs), cb, ib, *pw.slots[0, 4:9]])
            self._shared[key] = region
        region["refs"] += 1
        self._region[i] = region
        self._owner_world[i] = world
        self.slots[i] = region["slot"]
        self.installs += 1
        garbage = sum(self._used[k] for k in ("obs", "cells", "items")) - self._live()
        if garbage > max(4096, 2 * self._live()):
            self._compact()

    def _release(self, i: int) -> None:
        r = self._region[i]
        if r is None:
            return
        r["refs"] -= 1
        if r["refs"] == 0:
            self._shared.pop(id(r["world"]), None)
            self._live_rows -= self._rows(r)
        self._region[i] = None
        self._owner_world[i] = None

    def _compact(self) -> None:
        """Rewrite the arrays with only the regions in use."""
        worlds = list(self._owner_world)
        n = self.n
        fresh = SlotTable(n, self.dim, self.ground)
        for i, w in enumerate(worlds):
            if w is not None:
                fresh.set(i, w)
        for name in ("obs", "poly", "cells", "items", "slots", "_used", "_region", "_owner_world", "_shared", "_live_rows"):
            setattr(self, name, getattr(fresh, name))
        self.compactions += 1
