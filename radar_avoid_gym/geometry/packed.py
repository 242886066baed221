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
takes larger cells instead of gigabytes.

Everything lives in the cube ``[-MAX_EXTENT, MAX_EXTENT]`` (m) on every axis: each obstacle wholly
(its coordinates, its size, and the two together), a region's corners, and the points, radii and
ranges of a query. :func:`check_rows` enforces it for the obstacles, with a ``ValueError`` naming
the obstacle and its parameter. The cap is where float64 keeps the compiled queries exact
(see :data:`MAX_EXTENT`).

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
from . import kinds as K
from .rowcheck import first_bad_row

#: Most grid cells per axis of one field.
MAX_GRID_SIDE = 512
#: Largest coordinate magnitude (m) the geometry accepts, on every axis: obstacles (wholly, sizes
#: included), regions, query points, radii and radar ranges lie in [-MAX_EXTENT, MAX_EXTENT].
#: Chosen by measurement against a 100-digit reference (``tests/geometry/geo_extent_cases.py``):
#: float64 rounding in the kernels grows as about 1e-16 times the coordinates, so a zero-thickness
#: wall starts to tunnel through the swept test (contact within :data:`~.compiled.CONTACT_TOLERANCE`,
#: 1e-7 m) from about 5e8 m, and clearance loses a millimetre from about 1e13 m. At 1e7 m the
#: largest error measured is 1.4e-9 m, 70 times below the contact tolerance.
MAX_EXTENT = 1e7

OBS_COLS = C.OBS_COLS
KINDS = K.KINDS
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


def finish_rows(obs: np.ndarray, poly: np.ndarray, what: str = "rows") -> None:
    """Fill the bounding-box columns of packed rows (in place). Unknown kinds and polygon rows that
    do not point at 3 to 8 vertices of ``poly`` raise ValueError (before the compiled fill reads
    them); the parameters themselves are checked by :func:`check_rows`."""
    if len(obs):
        if poly.ndim != 3 or poly.shape[1:] != (8, 5):
            raise ValueError(f"poly must be a (P, 8, 5) polygon table, got shape {poly.shape}")
        if C.fill_boxes(obs, poly) >= 0:  # name the culprit (the compiled fill stopped before it)
            kinds = obs[:, 0]
            ok = np.isin(kinds, KINDS)
            if not ok.all():
                i = int(np.flatnonzero(~ok)[0])
                raise ValueError(f"{what}[{i}]: unknown obstacle kind {float(kinds[i])!r}; known: {KINDS}")
            _check_polygon_refs(obs, poly, what)
            raise AssertionError("fill_boxes refused a row that the checks accept")  # pragma: no cover


def _check_polygon_refs(obs: np.ndarray, poly: np.ndarray, what: str) -> None:
    rows = np.flatnonzero(obs[:, 0] == K.POLYGON)
    if len(rows) == 0:
        return
    if poly.ndim != 3 or poly.shape[1:] != (8, 5):
        raise ValueError(f"poly must be a (P, 8, 5) polygon table, got shape {poly.shape}")
    idx, cnt = obs[rows, 1], obs[rows, 2]
    bad = ~(
        (idx >= 0)
        & (idx < len(poly))
        & (idx == np.floor(idx))
        & (cnt >= 3)
        & (cnt <= poly.shape[1])
        & (cnt == np.floor(cnt))
    )
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{what}[{int(rows[k])}] (Polygon): polygon index {float(idx[k])!r} must be an integer in "
            f"[0, P - 1] (P = {len(poly)} polygons in poly) and vertex count {float(cnt[k])!r} one in "
            f"[3, {poly.shape[1]}]"
        )


#: Per kind: the primitive's name and, per parameter column p0.., its name and role: "c" a
#: coordinate (|v| <= MAX_EXTENT), "s" a size (0 <= v <= MAX_EXTENT), "p" a positive size
#: (0 < v <= MAX_EXTENT, as the primitive requires), "u" a cosine / sine.
_PARAMS = {
    K.CIRCLE: ("Circle", (("center[0]", "c"), ("center[1]", "c"), ("radius", "s"))),
    K.SEGMENT: ("Segment", (("a[0]", "c"), ("a[1]", "c"), ("b[0]", "c"), ("b[1]", "c"), ("radius", "s"))),
    K.POLYGON: ("Polygon", ()),
    K.SPHERE: ("Sphere", (("center[0]", "c"), ("center[1]", "c"), ("center[2]", "c"), ("radius", "s"))),
    K.CAPSULE: (
        "Capsule",
        (("a[0]", "c"), ("a[1]", "c"), ("a[2]", "c"), ("b[0]", "c"), ("b[1]", "c"), ("b[2]", "c"), ("radius", "s")),
    ),
    K.CYLINDER: ("Cylinder", (("center[0]", "c"), ("center[1]", "c"), ("radius", "s"), ("z_min", "c"), ("z_max", "c"))),
    K.BOX: (
        "Box",
        (
            ("center[0]", "c"),
            ("center[1]", "c"),
            ("center[2]", "c"),
            ("half_extents[0]", "p"),
            ("half_extents[1]", "p"),
            ("half_extents[2]", "p"),
            ("cos(yaw)", "u"),
            ("sin(yaw)", "u"),
        ),
    ),
}
_KINDS_OF_DIM = {2: K.KINDS_2D, 3: K.KINDS_3D}


def extent_interval() -> str:
    """``"[-1e+07, 1e+07] m"``: the supported coordinate range, for error messages."""
    return f"[{-MAX_EXTENT:g}, {MAX_EXTENT:g}] m"


def _z_extent(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lowest and highest z (m) of 3D packed rows (0 for 2D kinds)."""
    k = obs[:, 0]
    zlo = np.zeros(len(obs))
    zhi = np.zeros(len(obs))
    m = k == K.SPHERE
    zlo[m], zhi[m] = obs[m, 3] - obs[m, 4], obs[m, 3] + obs[m, 4]
    m = k == K.CAPSULE
    zlo[m] = np.minimum(obs[m, 3], obs[m, 6]) - obs[m, 7]
    zhi[m] = np.maximum(obs[m, 3], obs[m, 6]) + obs[m, 7]
    m = k == K.CYLINDER
    zlo[m], zhi[m] = obs[m, 4], obs[m, 5]
    m = k == K.BOX
    zlo[m], zhi[m] = obs[m, 3] - obs[m, 6], obs[m, 3] + obs[m, 6]
    return zlo, zhi


def check_rows(dim: int, obs: np.ndarray, poly: np.ndarray, what: str = "rows", given_boxes: bool = False) -> None:
    """Refuse packed rows (N, 13) that the kernels cannot answer exactly, with a ``ValueError`` that
    names the obstacle (``what[i]``, its kind) and the parameter: a kind of the other dimension, a
    NaN / inf parameter, a coordinate outside [-MAX_EXTENT, MAX_EXTENT] m, a size (radius, half
    extent) outside [0, MAX_EXTENT] m (a box's half extents must be > 0), an obstacle that reaches
    beyond MAX_EXTENT on some axis (its coordinates plus its size), a cylinder with z_min >= z_max,
    a box whose (cos, sin) of yaw is not a unit pair, a polygon row that does not point at the edge
    table of a convex counter-clockwise polygon of 3 to 8 finite vertices in ``poly``, and (with
    ``given_boxes``) bounding-box columns that do not hold the obstacle. The bounding-box columns
    are not read otherwise. One compiled pass (:mod:`.rowcheck`); numpy names the culprit."""
    if len(obs) == 0:
        return
    bad = int(
        first_bad_row(
            np.ascontiguousarray(obs, dtype=np.float64),
            np.ascontiguousarray(poly, dtype=np.float64),
            int(dim),
            float(MAX_EXTENT),
            bool(given_boxes),
        )
    )
    if bad >= 0:
        with np.errstate(all="ignore"):  # NaN and huge values are what is being explained
            _explain_rows(dim, obs, poly, what, given_boxes, bad)


def _explain_rows(dim: int, given: np.ndarray, poly: np.ndarray, what: str, given_boxes: bool, bad: int) -> None:
    """Raise the ValueError that names the first refused row's problem (``bad``: the compiled check's row)."""
    interval = extent_interval()
    obs = given.copy()
    kinds = obs[:, 0]
    ok = np.isin(kinds, _KINDS_OF_DIM[dim])
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        names = ", ".join(f"{_PARAMS[k][0]} ({k})" for k in _KINDS_OF_DIM[dim])
        raise ValueError(
            f"{what}[{i}]: kind {float(kinds[i])!r} is not a {dim}D obstacle; a {dim}D world holds {names}"
        )
    is_poly = kinds == K.POLYGON
    if is_poly.any():
        _check_polygon_rows(obs, poly, np.flatnonzero(is_poly), what, interval)
    C.fill_boxes(obs, poly)  # the obstacles' own boxes (the copy's)
    for code, (kind_name, params) in _PARAMS.items():
        rows = np.flatnonzero(kinds == code)
        if len(rows) == 0 or code == K.POLYGON:
            continue
        vals = obs[rows, 1 : 1 + len(params)]
        for j, (pname, role) in enumerate(params):
            v = vals[:, j]
            if role == "c":
                wrong = ~(np.abs(v) <= MAX_EXTENT)
                rule = f"must be finite and in {interval} (MAX_EXTENT)"
            elif role in "sp":
                wrong = ~(((v >= 0.0) if role == "s" else (v > 0.0)) & (v <= MAX_EXTENT))
                rule = f"must be finite and in {'[' if role == 's' else '('}0, {MAX_EXTENT:g}] m (MAX_EXTENT)"
            else:
                wrong = ~np.isfinite(v)
                rule = "must be finite"
            if wrong.any():
                k = int(np.flatnonzero(wrong)[0])
                raise ValueError(f"{what}[{int(rows[k])}] ({kind_name}): {pname} = {float(v[k])!r} {rule}")
        if code == K.CYLINDER:
            wrong = ~(vals[:, 3] < vals[:, 4])
            if wrong.any():
                k = int(np.flatnonzero(wrong)[0])
                raise ValueError(
                    f"{what}[{int(rows[k])}] (Cylinder): z_min {float(vals[k, 3])!r} must be < "
                    f"z_max {float(vals[k, 4])!r}"
                )
        if code == K.BOX:
            wrong = ~(np.abs(vals[:, 6] ** 2 + vals[:, 7] ** 2 - 1.0) <= 1e-9)
            if wrong.any():
                k = int(np.flatnonzero(wrong)[0])
                raise ValueError(
                    f"{what}[{int(rows[k])}] (Box): (cos(yaw), sin(yaw)) = ({float(vals[k, 6])!r}, "
                    f"{float(vals[k, 7])!r}) must be a unit pair"
                )
    # each obstacle wholly inside the cube: its coordinates plus its size
    zlo, zhi = _z_extent(obs) if dim == 3 else (np.zeros(len(obs)), np.zeros(len(obs)))
    reach = np.stack([-obs[:, 9], -obs[:, 10], obs[:, 11], obs[:, 12], -zlo, zhi], axis=1)
    wrong = ~np.all(reach <= MAX_EXTENT, axis=1)
    if wrong.any():
        i = int(np.flatnonzero(wrong)[0])
        j = int(np.argmax(np.where(np.isnan(reach[i]), np.inf, reach[i])))
        axis, sign = "xyxyzz"[j], (-1.0 if j in (0, 1, 4) else 1.0)
        kind_name = _PARAMS[int(kinds[i])][0]
        raise ValueError(
            f"{what}[{i}] ({kind_name}) reaches {axis} = {float(sign * reach[i, j])!r} m (its coordinates plus "
            f"its size); every obstacle must lie within {interval} on every axis (MAX_EXTENT)"
        )
    if given_boxes:
        lo_ok = given[:, 9:11] <= obs[:, 9:11] + 1e-9 * (1.0 + np.abs(obs[:, 9:11]))
        hi_ok = given[:, 11:13] >= obs[:, 11:13] - 1e-9 * (1.0 + np.abs(obs[:, 11:13]))
        off = ~(np.all(lo_ok, axis=1) & np.all(hi_ok, axis=1))
        if off.any():
            i = int(np.flatnonzero(off)[0])
            raise ValueError(
                f"{what}[{i}]: its bounding-box columns {given[i, 9:13].tolist()} do not hold the "
                f"obstacle ({obs[i, 9:13].tolist()}); pass boxes=None to have them filled"
            )
    raise ValueError(
        f"{what}[{bad}]: its parameters {given[bad, :9].tolist()} are outside the ranges check_rows "
        f"states (unused columns must be finite)"
    )


def _check_polygon_rows(obs: np.ndarray, poly: np.ndarray, rows: np.ndarray, what: str, interval: str) -> None:
    """The polygon rows ``rows`` point at edge tables that are what ``world.pack_polygons`` writes
    for a convex counter-clockwise polygon: all 8 vertices (the kernels read the padding too) finite
    and within the cube, each used edge's outward unit normal and offset d = n.v, the padding
    repeating vertex 0 with a zero normal and d = 1."""
    _check_polygon_refs(obs, poly, what)
    idx, cnt = obs[rows, 1].astype(np.int64), obs[rows, 2].astype(np.int64)
    tables = poly[idx]  # (n, 8, 5)
    verts = tables[:, :, :2]
    bad_vertex = ~np.all(np.abs(verts) <= MAX_EXTENT, axis=2)
    if bad_vertex.any():
        k, m = (int(v[0]) for v in np.nonzero(bad_vertex))
        raise ValueError(
            f"{what}[{int(rows[k])}] (Polygon): vertices[{m}] = {verts[k, m].tolist()} must be "
            f"finite and in {interval} (MAX_EXTENT)"
        )
    if not np.all(np.isfinite(tables)):
        bad = ~np.all(np.isfinite(tables), axis=(1, 2))
        raise ValueError(f"{what}[{int(rows[int(np.flatnonzero(bad)[0])])}] (Polygon): its edge table holds NaN or inf")
    j = np.arange(poly.shape[1])[None, :]
    used = j < cnt[:, None]
    nxt = np.where(used, (j + 1) % cnt[:, None], 0)
    edge = np.take_along_axis(verts, nxt[:, :, None], axis=1) - verts
    length = np.hypot(edge[:, :, 0], edge[:, :, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        nrm = np.stack([edge[:, :, 1], -edge[:, :, 0]], axis=2) / length[:, :, None]
        d = np.einsum("pkj,pkj->pk", nrm, verts)
        after = np.take_along_axis(edge, nxt[:, :, None], axis=1)
        turn = edge[:, :, 0] * after[:, :, 1] - edge[:, :, 1] * after[:, :, 0]
    tol = 1e-9 * (1.0 + np.abs(d))
    ok_used = (
        (length > 0.0)
        & np.all(np.abs(tables[:, :, 2:4] - nrm) <= 1e-9, axis=2)
        & (np.abs(tables[:, :, 4] - d) <= tol)
        & (turn >= -1e-9 * length * np.roll(length, -1, axis=1))
    )
    ok_pad = np.all(verts == verts[:, :1], axis=2) & np.all(tables[:, :, 2:4] == 0.0, axis=2) & (tables[:, :, 4] == 1.0)
    bad = ~np.all(np.where(used, ok_used, ok_pad), axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{what}[{int(rows[k])}] (Polygon): its edge table in poly[{int(idx[k])}] is not that of a "
            f"convex counter-clockwise polygon of its {int(cnt[k])} vertices (world.pack_polygons writes it)"
        )


def grid_geometry(lo: np.ndarray, hi: np.ndarray, cell_size: float) -> tuple[float, float, float, int, int]:
    """(ox, oy, cell, nx, ny) of a bounded grid over the x-y box [lo, hi]."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    x0, y0, x1, y1 = float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])
    ex, ey = x1 - x0, y1 - y0
    # written so that NaN fails every comparison
    if not (max(abs(x0), abs(y0), abs(x1), abs(y1)) <= MAX_EXTENT and ex >= 0.0 and ey >= 0.0):
        raise ValueError(
            f"the field spans x-y [{lo.tolist()}, {hi.tolist()}] m, beyond the supported {extent_interval()} "
            "(MAX_EXTENT)"
        )
    if not (
        isinstance(cell_size, (int, float, np.integer, np.floating))
        and not isinstance(cell_size, (bool, np.bool_))
        and math.isfinite(cell_size)
        and cell_size > 0
    ):
        raise ValueError(f"cell_size must be a finite number > 0 m, got {cell_size!r}")
    cell = max(float(cell_size), max(ex, ey) / MAX_GRID_SIDE)
    nx = max(1, min(MAX_GRID_SIDE, int(math.ceil(ex / cell))))
    ny = max(1, min(MAX_GRID_SIDE, int(math.ceil(ey / cell))))
    return x0, y0, cell, nx, ny


def build_grid(
    obs: np.ndarray, lo: np.ndarray, hi: np.ndarray, cell_size: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"SlotTable needs n >= 1 slots (an integer), got {n!r:.80}")
        if isinstance(dim, (bool, np.bool_)) or dim not in (2, 3):
            raise ValueError(f"SlotTable dim must be 2 or 3, got {dim!r:.80}")
        if not isinstance(ground, (bool, np.bool_)):
            raise ValueError(f"SlotTable ground must be a bool, got {ground!r:.80}")
        self.n, self.dim, self.ground = int(n), int(dim), bool(ground)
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
        """Install ``world`` (a single-field World of this table's dim) in slot ``i`` (an integer in
        [0, n - 1]); the table's own ``ground`` applies to every slot."""
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)) or not 0 <= i < self.n:
            raise ValueError(f"slot index must be an integer in [0, {self.n - 1}], got {i!r:.80}")
        if self._owner_world[i] is world:
            return
        pw = getattr(world, "packed", None)
        if not isinstance(pw, PackedWorld) or pw.n_slots != 1 or pw.dim != self.dim:
            raise ValueError(
                f"slot {i} takes a single-field World of dim {self.dim}, got {type(world).__name__}"
                + (f" (dim {pw.dim}, {pw.n_slots} fields)" if isinstance(pw, PackedWorld) else "")
            )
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
            self.obs[ob : ob + len(obs)] = obs
            if len(poly):
                self.poly[pb : pb + len(poly)] = poly
                rows = self.obs[ob : ob + len(obs)]
                m = rows[:, 0] == K.POLYGON
                rows[m, 1] += pb
            self.cells[cb : cb + len(cells)] = cells
            self.items[ib : ib + len(items)] = items
            slot = pw.slots[0].copy()
            slot[0:4] = (ob, len(obs), cb, ib)
            region["slot"] = slot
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
        for name in (
            "obs",
            "poly",
            "cells",
            "items",
            "slots",
            "_used",
            "_region",
            "_owner_world",
            "_shared",
            "_live_rows",
        ):
            setattr(self, name, getattr(fresh, name))
        self.compactions += 1
