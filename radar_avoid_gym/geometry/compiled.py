"""Compiled geometry: per-query kernels over the packed world (numba, ``cache=True``, serial).

Everything here works on the packed layout of :mod:`radar_avoid_gym.geometry.packed`
(metres, world frame):

* ``obs`` float64 (N, OBS_COLS): one row per obstacle, ``[kind, p0 .. p7, xlo, ylo, xhi, yhi]``;
  the parameter row ``p`` follows the kind (see ``packed``); the last four columns are the x-y
  bounding box.
* ``poly`` float64 (P, 8, 5): 2D convex polygons, per edge ``[vx, vy, nx, ny, d]`` (half-plane
  n.x <= d, padding n = 0, d = 1; padding vertices repeat the first).
* ``slots`` float64 (S, SLOT_COLS): one row per field ("slot"): ``[obs_base, n_obs, cell_base,
  item_base, nx, ny, ox, oy, cell]``; its grid has nx x ny cells of ``cell`` m from (ox, oy).
* ``cells`` int64: per slot, nx * ny + 1 CSR row starts (relative to ``item_base``).
* ``items`` int64: obstacle ids relative to ``obs_base``.

The grid queries take these as one :class:`PackedArrays` value, always their first argument.

A query names its slot. Each grid walk visits the cells its x-y box overlaps, tests each
obstacle once (in the first visited cell it shares with the box) and its bounding box before
the exact geometry. Per-query functions (``*_row``) are what the fused step kernel calls; the
``*_batch`` drivers loop over rows. Default inlining (except the two per-row sensing queries,
:func:`scan_row_2d` and :func:`clearance_row`, inlined into their few callers: the call,
which hands over every table array, cost more than an uneventful query), no fastmath (the results equal the numpy
reference oracles in ``tests/`` to rounding).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .jit import borrowing
from .kinds import BOX, CAPSULE, CIRCLE, CYLINDER, POLYGON, SEGMENT, SPHERE  # noqa: F401 (re-exported)


OBS_COLS = 13
SLOT_COLS = 9


class PackedArrays(NamedTuple):
    """The packed world as one value, the first argument of every grid query (``*_row``,
    ``box_candidates*``): ``obs``, ``poly``, ``slots``, ``cells``, ``items`` as in the module
    docstring, and ``ground`` (the half-space z < 0 is solid: 3D fields).

    The per-obstacle primitives (``sdf_*``, ``ray_2d``, ``projection_2d``, ``swept_pair``) take
    the rows they read, ``(obs, poly, i)``, not the grid. The ``*_batch`` drivers, called from
    Python, take the arrays one by one and name them here: numba unboxes a NamedTuple argument
    from Python through attribute reads (about 4 us a call), an array in C (0.1 us).
    """

    obs: np.ndarray
    poly: np.ndarray
    slots: np.ndarray
    cells: np.ndarray
    items: np.ndarray
    ground: bool


#: Distances within this many metres of the radius count as contact in the swept test.
CONTACT_TOLERANCE = 1e-7
_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0
_GOLDEN_ITERATIONS = 48
_BISECTIONS = 40


# ---------------------------------------------------------------------- primitives, 2D
@borrowing
def _seg_t(px, py, ax, ay, bx, by):
    abx, aby = bx - ax, by - ay
    den = abx * abx + aby * aby
    t = ((px - ax) * abx + (py - ay) * aby) / (den if den > 0.0 else 1.0)
    return min(max(t, 0.0), 1.0)


@borrowing
def _capsule_sdf_2d(px, py, ax, ay, bx, by, r):
    t = _seg_t(px, py, ax, ay, bx, by)
    qx, qy = ax + t * (bx - ax), ay + t * (by - ay)
    dx, dy = px - qx, py - qy
    return math.sqrt(dx * dx + dy * dy) - r


@borrowing
def _capsule_proj_2d(px, py, ax, ay, bx, by, r):
    t = _seg_t(px, py, ax, ay, bx, by)
    qx, qy = ax + t * (bx - ax), ay + t * (by - ay)
    dx, dy = px - qx, py - qy
    n = math.sqrt(dx * dx + dy * dy)
    s = r / (n if n > 0.0 else 1.0) if n > r else 1.0
    return qx + dx * s, qy + dy * s


@borrowing
def _poly_edge_nearest(px, py, pv):
    """Nearest point on the boundary edges of polygon ``pv`` (8, 5) and its distance."""
    best = np.inf
    bx = by = 0.0
    for k in range(8):
        k1 = (k + 1) % 8
        ax, ay = pv[k, 0], pv[k, 1]
        ex, ey = pv[k1, 0] - ax, pv[k1, 1] - ay
        den = ex * ex + ey * ey
        t = ((px - ax) * ex + (py - ay) * ey) / (den if den > 0.0 else 1.0)
        t = min(max(t, 0.0), 1.0)
        qx, qy = ax + t * ex, ay + t * ey
        d = math.sqrt((qx - px) * (qx - px) + (qy - py) * (qy - py))
        if d < best:
            best, bx, by = d, qx, qy
    return best, bx, by


@borrowing
def _poly_depth(px, py, pv):
    """max over real edges of n.p - d: <= 0 inside (minus the distance to the nearest edge line)."""
    depth = -np.inf
    for k in range(8):
        nx, ny = pv[k, 2], pv[k, 3]
        if nx != 0.0 or ny != 0.0:
            v = nx * px + ny * py - pv[k, 4]
            if v > depth:
                depth = v
    return depth


@borrowing
def sdf_2d(obs, poly, i, px, py):
    """Signed distance (m) from (px, py) to obstacle ``i`` (negative inside)."""
    kind = int(obs[i, 0])
    if kind == CIRCLE:
        dx, dy = px - obs[i, 1], py - obs[i, 2]
        return math.sqrt(dx * dx + dy * dy) - obs[i, 3]
    if kind == SEGMENT:
        return _capsule_sdf_2d(px, py, obs[i, 1], obs[i, 2], obs[i, 3], obs[i, 4], obs[i, 5])
    pv = poly[int(obs[i, 1])]
    depth = _poly_depth(px, py, pv)
    if depth <= 0.0:
        return depth
    return _poly_edge_nearest(px, py, pv)[0]


@borrowing
def projection_2d(obs, poly, i, px, py):
    """Nearest point of obstacle ``i`` to (px, py); the point itself when inside."""
    kind = int(obs[i, 0])
    if kind == CIRCLE:
        return _capsule_proj_2d(px, py, obs[i, 1], obs[i, 2], obs[i, 1], obs[i, 2], obs[i, 3])
    if kind == SEGMENT:
        return _capsule_proj_2d(px, py, obs[i, 1], obs[i, 2], obs[i, 3], obs[i, 4], obs[i, 5])
    pv = poly[int(obs[i, 1])]
    inside = True
    for k in range(8):
        if pv[k, 2] * px + pv[k, 3] * py - pv[k, 4] > 0.0:
            inside = False
    if inside:
        return px, py
    _, bx, by = _poly_edge_nearest(px, py, pv)
    return bx, by


@borrowing
def _ray_circle(ox, oy, ux, uy, cx, cy, r):
    """First t >= 0 with |o + t u - c| <= r (unit u); 0 inside; inf if none."""
    dx, dy = ox - cx, oy - cy
    b = dx * ux + dy * uy
    cc = dx * dx + dy * dy - r * r
    if cc <= 0.0:
        return 0.0
    disc = b * b - cc
    sq = math.sqrt(max(disc, 0.0))
    t1 = -b + sq
    if disc >= 0.0 and t1 >= 0.0:
        return max(-b - sq, 0.0)
    return np.inf


@borrowing
def _ray_capsule_2d(ox, oy, ux, uy, ax, ay, bx, by, r):
    t = min(_ray_circle(ox, oy, ux, uy, ax, ay, r), _ray_circle(ox, oy, ux, uy, bx, by, r))
    abx, aby = bx - ax, by - ay
    length = math.hypot(abx, aby)
    if not length > 0.0:
        return t
    inv = 1.0 / length
    cx, cy = abx * inv, aby * inv
    d0, d1 = ox - ax, oy - ay
    lx, ly = d0 * cx + d1 * cy, d1 * cx - d0 * cy
    vx, vy = ux * cx + uy * cy, uy * cx - ux * cy
    in_x = lx >= 0.0 and lx <= length
    in_y = ly >= -r and ly <= r
    if vx != 0.0:
        x0, x1 = -lx / vx, (length - lx) / vx
        ex_lo, ex_hi = min(x0, x1), max(x0, x1)
    elif in_x:
        ex_lo, ex_hi = -np.inf, np.inf
    else:
        ex_lo, ex_hi = np.inf, -np.inf
    if vy != 0.0:
        y0, y1 = (-r - ly) / vy, (r - ly) / vy
        ey_lo, ey_hi = min(y0, y1), max(y0, y1)
    elif in_y:
        ey_lo, ey_hi = -np.inf, np.inf
    else:
        ey_lo, ey_hi = np.inf, -np.inf
    enter = max(max(ex_lo, ey_lo), 0.0)
    leave = min(ex_hi, ey_hi)
    if enter <= leave + 1e-9:
        return min(t, enter)
    return t


@borrowing
def _ray_poly(ox, oy, ux, uy, pv):
    """Cyrus-Beck: first hit of the ray with the convex polygon (0 inside, inf if none)."""
    t_enter, t_exit = -np.inf, np.inf
    for k in range(8):
        nx, ny = pv[k, 2], pv[k, 3]
        num = pv[k, 4] - (nx * ox + ny * oy)
        den = nx * ux + ny * uy
        if den < 0.0:
            t_enter = max(t_enter, num / den)
        elif den > 0.0:
            t_exit = min(t_exit, num / den)
        elif num < 0.0:
            return np.inf
    t_enter = max(t_enter, 0.0)
    if t_enter <= t_exit + 1e-9:
        return t_enter
    return np.inf


@borrowing
def ray_2d(obs, poly, i, ox, oy, ux, uy):
    kind = int(obs[i, 0])
    if kind == CIRCLE:
        return _ray_circle(ox, oy, ux, uy, obs[i, 1], obs[i, 2], obs[i, 3])
    if kind == SEGMENT:
        return _ray_capsule_2d(ox, oy, ux, uy, obs[i, 1], obs[i, 2], obs[i, 3], obs[i, 4], obs[i, 5])
    return _ray_poly(ox, oy, ux, uy, poly[int(obs[i, 1])])


# ---------------------------------------------------------------------- primitives, 3D
@borrowing
def _seg_proj_3d(px, py, pz, ax, ay, az, bx, by, bz):
    abx, aby, abz = bx - ax, by - ay, bz - az
    den = abx * abx + aby * aby + abz * abz
    t = ((px - ax) * abx + (py - ay) * aby + (pz - az) * abz) / (den if den > 0.0 else 1.0)
    t = min(max(t, 0.0), 1.0)
    return ax + t * abx, ay + t * aby, az + t * abz


@borrowing
def _box_local(obs, i, px, py, pz):
    dx, dy, dz = px - obs[i, 1], py - obs[i, 2], pz - obs[i, 3]
    c, s = obs[i, 7], obs[i, 8]
    return c * dx + s * dy, -s * dx + c * dy, dz


@borrowing
def sdf_3d(obs, i, px, py, pz):
    """Signed distance (m) from p to obstacle ``i`` (ground excluded)."""
    kind = int(obs[i, 0])
    if kind == SPHERE:
        dx, dy, dz = px - obs[i, 1], py - obs[i, 2], pz - obs[i, 3]
        return math.sqrt(dx * dx + dy * dy + dz * dz) - obs[i, 4]
    if kind == CAPSULE:
        qx, qy, qz = _seg_proj_3d(px, py, pz, obs[i, 1], obs[i, 2], obs[i, 3], obs[i, 4], obs[i, 5], obs[i, 6])
        dx, dy, dz = px - qx, py - qy, pz - qz
        return math.sqrt(dx * dx + dy * dy + dz * dz) - obs[i, 7]
    if kind == CYLINDER:
        dx, dy = px - obs[i, 1], py - obs[i, 2]
        dr = math.sqrt(dx * dx + dy * dy) - obs[i, 3]
        dz = max(obs[i, 4] - pz, pz - obs[i, 5])
        a, b = max(dr, 0.0), max(dz, 0.0)
        return math.sqrt(a * a + b * b) + min(max(dr, dz), 0.0)
    lx, ly, lz = _box_local(obs, i, px, py, pz)
    qx, qy, qz = abs(lx) - obs[i, 4], abs(ly) - obs[i, 5], abs(lz) - obs[i, 6]
    a, b, c = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
    return math.sqrt(a * a + b * b + c * c) + min(max(qx, max(qy, qz)), 0.0)


@borrowing
def sdf_any(obs, poly, i, dim, px, py, pz):
    if dim == 2:
        return sdf_2d(obs, poly, i, px, py)
    return sdf_3d(obs, i, px, py, pz)


# ---------------------------------------------------------------------- the grid walk
@borrowing
def _file_range(lo, hi, o, cs, n):
    """Inclusive cell range [i0, i1] an obstacle box [lo, hi] is filed under on an axis of n
    cells: clamped into the grid (which spans every obstacle), in floating point before the
    conversion, so far or huge boxes never overflow."""
    f0 = min(max(math.floor((lo - o) / cs), 0.0), n - 1.0)
    f1 = min(max(math.floor((hi - o) / cs), 0.0), n - 1.0)
    return int(f0), int(f1)


@borrowing
def _cell_range(lo, hi, o, cs, n):
    """Inclusive cell range [i0, i1] a query box [lo, hi] visits (empty, i1 < i0, when it lies
    off the grid, where no obstacle is)."""
    f0 = math.floor((lo - o) / cs)
    f1 = math.floor((hi - o) / cs)
    if not (f1 >= 0.0 and f0 <= n):  # also catches NaN
        return 0, -1
    return int(min(max(f0, 0.0), n - 1.0)), int(min(max(f1, 0.0), n - 1.0))


@borrowing
def _slot_window(w, s, xlo, ylo, xhi, yhi):
    """Where the grid items of slot ``s`` start (obstacle, cell and item bases), its cells per x
    column, and the inclusive cell ranges the query box [xlo, xhi] x [ylo, yhi] visits (empty,
    i1 < i0, for an empty slot or a box off the grid)."""
    slots = w.slots
    base, cb, ib, nyi = int(slots[s, 0]), int(slots[s, 2]), int(slots[s, 3]), int(slots[s, 5])
    if int(slots[s, 1]) == 0:
        return base, cb, ib, nyi, 0, -1, 0, -1
    nx, ny, ox, oy, cs = slots[s, 4], slots[s, 5], slots[s, 6], slots[s, 7], slots[s, 8]
    i0x, i1x = _cell_range(xlo, xhi, ox, cs, nx)
    i0y, i1y = _cell_range(ylo, yhi, oy, cs, ny)
    return base, cb, ib, nyi, i0x, i1x, i0y, i1y


@borrowing
def box_candidates(w, s, xlo, ylo, xhi, yhi, out):
    """Write into ``out`` the global ids of the obstacles of slot ``s`` whose x-y bounding box
    overlaps [xlo, xhi] x [ylo, yhi]; return their count. An obstacle filed under several of
    the visited cells appears once per cell (every query here takes a minimum, so repeats only
    cost time; :meth:`World.candidates` removes them). ``out`` must hold the slot's grid items."""
    base, cb, ib, nyi, i0x, i1x, i0y, i1y = _slot_window(w, s, xlo, ylo, xhi, yhi)
    if i1x < i0x or i1y < i0y:
        return 0
    obs, cells, items = w.obs, w.cells, w.items
    m = 0
    for cx in range(i0x, i1x + 1):
        c0 = cb + cx * nyi
        # the cells of one x column are consecutive: one run of items per column
        for k in range(ib + cells[c0 + i0y], ib + cells[c0 + i1y + 1]):
            g = base + items[k]
            if obs[g, 9] > xhi or obs[g, 11] < xlo or obs[g, 10] > yhi or obs[g, 12] < ylo:
                continue
            out[m] = g
            m += 1
    return m


@njit(cache=True)
def box_candidates_of(obs, slots, cells, items, s, xlo, ylo, xhi, yhi, out):
    """:func:`box_candidates` for a caller in Python (the arrays one by one)."""
    return box_candidates(
        PackedArrays(obs, np.zeros((0, 8, 5)), slots, cells, items, False), s, xlo, ylo, xhi, yhi, out
    )


@borrowing
def box_candidates_unique(w, s, xlo, ylo, xhi, yhi, out):
    """:func:`box_candidates` with each obstacle once: it is taken in the first visited cell it
    is filed under (for the costly exact 3D cone ranges)."""
    base, cb, ib, nyi, i0x, i1x, i0y, i1y = _slot_window(w, s, xlo, ylo, xhi, yhi)
    if i1x < i0x or i1y < i0y:
        return 0
    obs, slots, cells, items = w.obs, w.slots, w.cells, w.items
    nx, ny, ox, oy, cs = slots[s, 4], slots[s, 5], slots[s, 6], slots[s, 7], slots[s, 8]
    m = 0
    for cx in range(i0x, i1x + 1):
        for cy in range(i0y, i1y + 1):
            c = cb + cx * nyi + cy
            for k in range(ib + cells[c], ib + cells[c + 1]):
                g = base + items[k]
                if obs[g, 9] > xhi or obs[g, 11] < xlo or obs[g, 10] > yhi or obs[g, 12] < ylo:
                    continue
                j0x, _ = _file_range(obs[g, 9], obs[g, 11], ox, cs, nx)
                j0y, _ = _file_range(obs[g, 10], obs[g, 12], oy, cs, ny)
                if cx == max(j0x, i0x) and cy == max(j0y, i0y):
                    out[m] = g
                    m += 1
    return m


@borrowing
def _slot_span(slots, s, px, py):
    """Distance from (px, py) beyond which no obstacle of slot ``s`` lies (its grid covers them)."""
    nx, ny, ox, oy, cs = slots[s, 4], slots[s, 5], slots[s, 6], slots[s, 7], slots[s, 8]
    dx = max(abs(px - ox), abs(px - (ox + nx * cs)))
    dy = max(abs(py - oy), abs(py - (oy + ny * cs)))
    return math.sqrt(dx * dx + dy * dy)


# ---------------------------------------------------------------------- clearance
@borrowing
def _box_gap(obs, g, px, py):
    """Distance (m) from (px, py) to the x-y bounding box of obstacle ``g`` (0 inside it): a
    lower bound of the obstacle's signed distance wherever it is positive."""
    gx = max(obs[g, 9] - px, 0.0, px - obs[g, 11])
    gy = max(obs[g, 10] - py, 0.0, py - obs[g, 12])
    return math.sqrt(gx * gx + gy * gy)


@borrowing
def _min_sdf_run(w, base, ib, c_from, c_to, dim, px, py, pz, xlo, ylo, xhi, yhi, best):
    """min(best, signed distance to the obstacles filed in the consecutive cells [c_from, c_to]);
    an obstacle whose bounding box lies outside p's reach, at ``best`` or farther, is not
    evaluated (its distance is at least that of its box, so it cannot lower ``best``)."""
    obs, poly, cells, items = w.obs, w.poly, w.cells, w.items
    for k in range(ib + cells[c_from], ib + cells[c_to + 1]):
        g = base + items[k]
        if obs[g, 9] > xhi or obs[g, 11] < xlo or obs[g, 10] > yhi or obs[g, 12] < ylo:
            continue
        if int(obs[g, 0]) == CIRCLE:  # the common case, without a call
            dx, dy = px - obs[g, 1], py - obs[g, 2]
            d = math.sqrt(dx * dx + dy * dy) - obs[g, 3]
        else:
            gap = _box_gap(obs, g, px, py)
            if gap > 0.0 and gap >= best:
                continue
            d = sdf_any(obs, poly, g, dim, px, py, pz)
        if d < best:
            best = d
    return best


@njit(cache=True, inline="always")
def clearance_row(w, dim, s, px, py, pz, cap, hint):
    """Signed distance from p to the nearest obstacle (or the ground) of slot ``s``, capped at
    ``cap`` (m; inf: exact). ``hint``: a known upper bound of the answer (inf: none), e.g. the
    distance to an obstacle point the radar scan found; it only sets the first search box.

    The search box widens from one cell (or the hint), visiting only the ring of cells each
    widening adds. An answer no larger than the margin of the visited block of cells (the
    distance from p to its nearest inner edge; the grid's outer edges do not count, no
    obstacle lies beyond them) is exact: every obstacle within that distance is filed in a
    visited cell. A widening goes straight to the best distance found so far, so most queries
    walk one or two boxes.
    """
    slots = w.slots
    best = pz if w.ground else np.inf
    if int(slots[s, 1]) == 0:
        return min(best, cap)
    base, cb, ib = int(slots[s, 0]), int(slots[s, 2]), int(slots[s, 3])
    nx, ny, ox, oy, cs = slots[s, 4], slots[s, 5], slots[s, 6], slots[s, 7], slots[s, 8]
    nyi, nxi = int(ny), int(nx)
    radius = min(cs, cap, hint)
    span = _slot_span(slots, s, px, py)
    # obstacles whose box misses the largest box cannot matter (their distance exceeds cap)
    bxlo, bylo, bxhi, byhi = px - cap, py - cap, px + cap, py + cap
    p0x, p1x, p0y, p1y = 0, -1, 0, -1  # cells visited so far (empty)
    while True:
        i0x, i1x = _cell_range(px - radius, px + radius, ox, cs, nx)
        i0y, i1y = _cell_range(py - radius, py + radius, oy, cs, ny)
        margin = radius
        if i1x >= i0x and i1y >= i0y:
            for cx in range(i0x, i1x + 1):
                c0 = cb + cx * nyi
                if p1x >= p0x and p0x <= cx <= p1x:
                    if i0y <= p0y - 1:
                        best = _min_sdf_run(
                            w, base, ib, c0 + i0y, c0 + p0y - 1, dim, px, py, pz, bxlo, bylo, bxhi, byhi, best
                        )
                    if p1y + 1 <= i1y:
                        best = _min_sdf_run(
                            w, base, ib, c0 + p1y + 1, c0 + i1y, dim, px, py, pz, bxlo, bylo, bxhi, byhi, best
                        )
                else:
                    best = _min_sdf_run(w, base, ib, c0 + i0y, c0 + i1y, dim, px, py, pz, bxlo, bylo, bxhi, byhi, best)
            p0x, p1x, p0y, p1y = i0x, i1x, i0y, i1y
            margin = np.inf
            if i0x > 0:
                margin = min(margin, px - (ox + i0x * cs))
            if i1x < nxi - 1:
                margin = min(margin, ox + (i1x + 1) * cs - px)
            if i0y > 0:
                margin = min(margin, py - (oy + i0y * cs))
            if i1y < nyi - 1:
                margin = min(margin, oy + (i1y + 1) * cs - py)
            margin = max(margin, radius)
        if best <= margin or radius >= cap or radius > span:
            break
        grown = best if best < np.inf else max(2.0 * radius, cs)
        radius = min(max(grown, radius * 1.0000001 + 1e-9), cap)
    return min(best, cap)


@njit(cache=True)
def clearance_batch(obs, poly, slots, cells, items, ground, dim, slot_of, points, cap, out):
    w = PackedArrays(obs, poly, slots, cells, items, ground)
    for r in range(points.shape[0]):
        pz = points[r, 2] if dim == 3 else 0.0
        out[r] = clearance_row(w, dim, slot_of[r], points[r, 0], points[r, 1], pz, cap, np.inf)


# ---------------------------------------------------------------------- swept collision
@borrowing
def _sdf_along(obs, poly, g, dim, ax, ay, az, dx, dy, dz, s):
    return sdf_any(obs, poly, g, dim, ax + s * dx, ay + s * dy, az + s * dz)


@borrowing
def swept_pair(obs, poly, g, dim, ax, ay, az, dx, dy, dz, radius):
    """First contact fraction in [0, 1] of a body of ``radius`` moving from a by d against
    obstacle ``g``, or 2.0 when none (golden section on the convex distance, then bisection)."""
    f0 = sdf_any(obs, poly, g, dim, ax, ay, az)
    touch = radius + CONTACT_TOLERANCE
    if f0 <= touch:
        return 0.0
    f1 = sdf_any(obs, poly, g, dim, ax + dx, ay + dy, az + dz)
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    # the distance is 1-Lipschitz: along the segment it stays above (f0 + f1 - |d|) / 2
    bound = 0.5 * (f0 + f1 - length)
    if bound > touch + 1e-9 * (1.0 + abs(f0) + abs(f1) + length):
        return 2.0
    lo, hi = 0.0, 1.0
    x1 = hi - _INV_PHI * (hi - lo)
    x2 = lo + _INV_PHI * (hi - lo)
    v1 = _sdf_along(obs, poly, g, dim, ax, ay, az, dx, dy, dz, x1)
    v2 = _sdf_along(obs, poly, g, dim, ax, ay, az, dx, dy, dz, x2)
    for _ in range(_GOLDEN_ITERATIONS):
        if v1 <= v2:
            hi = x2
            new = hi - _INV_PHI * (hi - lo)
            fn = _sdf_along(obs, poly, g, dim, ax, ay, az, dx, dy, dz, new)
            x2, v2, x1, v1 = x1, v1, new, fn
        else:
            lo = x1
            new = lo + _INV_PHI * (hi - lo)
            fn = _sdf_along(obs, poly, g, dim, ax, ay, az, dx, dy, dz, new)
            x1, v1, x2, v2 = x2, v2, new, fn
    s_mid = (lo + hi) / 2.0
    f_mid = _sdf_along(obs, poly, g, dim, ax, ay, az, dx, dy, dz, s_mid)
    s_min, f_min = 0.0, f0
    if f_mid < f_min:
        s_min, f_min = s_mid, f_mid
    if f1 < f_min:
        s_min, f_min = 1.0, f1
    if f_min > touch:
        return 2.0
    b_lo, b_hi = 0.0, s_min
    for _ in range(_BISECTIONS):
        mid = (b_lo + b_hi) / 2.0
        if _sdf_along(obs, poly, g, dim, ax, ay, az, dx, dy, dz, mid) <= touch:
            b_hi = mid
        else:
            b_lo = mid
    return b_hi


@borrowing
def swept_row(w, dim, s, p0, p1, radius, scratch):
    """(hit, fraction) of the body of ``radius`` moving from p0 to p1 in slot ``s``; fraction 1.0
    when no contact. ``p0``, ``p1``: arrays of ``dim`` coordinates."""
    frac = 2.0
    ax, ay = p0[0], p0[1]
    dx, dy = p1[0] - ax, p1[1] - ay
    az = p0[2] if dim == 3 else 0.0
    dz = (p1[2] - az) if dim == 3 else 0.0
    if w.ground:
        z0, z1 = az, az + dz
        if min(z0, z1) <= radius:
            if z0 <= radius:
                frac = 0.0
            else:
                den = z0 - z1
                frac = min(max((z0 - radius) / (den if den > 0.0 else 1.0), 0.0), 1.0)
    if int(w.slots[s, 1]) > 0 and frac > 0.0:
        xlo, xhi = min(ax, ax + dx) - radius, max(ax, ax + dx) + radius
        ylo, yhi = min(ay, ay + dy) - radius, max(ay, ay + dy) + radius
        m = box_candidates(w, s, xlo, ylo, xhi, yhi, scratch)
        for k in range(m):
            f = swept_pair(w.obs, w.poly, scratch[k], dim, ax, ay, az, dx, dy, dz, radius)
            if f < frac:
                frac = f
    if frac <= 1.0:
        return True, frac
    return False, 1.0


@njit(cache=True)
def swept_batch(obs, poly, slots, cells, items, ground, dim, slot_of, p0, p1, radius, hit, frac):
    w = PackedArrays(obs, poly, slots, cells, items, ground)
    scratch = np.empty(max(items.shape[0], 1), np.int64)
    for r in range(p0.shape[0]):
        h, f = swept_row(w, dim, slot_of[r], p0[r], p1[r], radius, scratch)
        hit[r] = h
        frac[r] = f


# ---------------------------------------------------------------------- 2D radar scan
@njit(cache=True, inline="always")
def scan_row_2d(w, s, px, py, ex, ey, max_range, half_angle, bins, out, scratch, edges):
    """Range (m) of the nearest obstacle point in each of ``bins`` equal slices of the sector of
    half angle ``half_angle`` (< pi/2) about the unit axis (ex, ey), written into ``out``
    (bins,); ``max_range`` where a slice sees nothing; 0 everywhere when p is inside an
    obstacle. Bin 0 is the rightmost (most clockwise) slice. ``edges``: float64 work space of
    (bins + 1, 2). Returns the smallest distance from p to an obstacle it evaluated (inf if
    none): an upper bound of the clearance.

    A candidate from the grid is rejected before the exact tests when a disc holding it (its
    own for a circle, else the disc about its bounding box) lies wholly outside one of the
    sector's two edge half-planes, or farther than every bin's current range."""
    for b in range(bins):
        out[b] = max_range
    seen = np.inf
    obs, poly = w.obs, w.poly
    if int(w.slots[s, 1]) == 0:
        return seen
    # the sector's x-y box: the apex, the two rim ends, and the arc's extreme point along each
    # axis direction that lies within the sector (cos of its angle to the axis >= cos half)
    c, sn = math.cos(half_angle), math.sin(half_angle)
    rx0, ry0 = c * ex + sn * ey, -sn * ex + c * ey  # edge 0 (rightmost), angle -half_angle
    rx1, ry1 = c * ex - sn * ey, sn * ex + c * ey  # edge bins (leftmost), angle +half_angle
    xlo, xhi = px + max_range * min(0.0, rx0, rx1), px + max_range * max(0.0, rx0, rx1)
    ylo, yhi = py + max_range * min(0.0, ry0, ry1), py + max_range * max(0.0, ry0, ry1)
    if ex >= c:
        xhi = px + max_range
    if -ex >= c:
        xlo = px - max_range
    if ey >= c:
        yhi = py + max_range
    if -ey >= c:
        ylo = py - max_range
    pad = 1e-9 * (1.0 + max_range + abs(px) + abs(py))
    m = box_candidates(w, s, xlo - pad, ylo - pad, xhi + pad, yhi + pad, scratch)
    width = 2.0 * half_angle / bins
    # outward normals of the two edge lines: the sector is where both n.(x - p) <= 0
    n0x, n0y = ry0, -rx0
    n1x, n1y = -ry1, rx1
    if bins > 1:
        for e in range(bins + 1):
            a = -half_angle + e * width
            ce, se = math.cos(a), math.sin(a)
            edges[e, 0], edges[e, 1] = ce * ex - se * ey, se * ex + ce * ey
    inside = False
    far = max_range  # the largest range of any bin (a candidate beyond it cannot matter)
    for k in range(m):
        g = scratch[k]
        if int(obs[g, 0]) == CIRCLE:
            cx, cy, rad = obs[g, 1], obs[g, 2], obs[g, 3]
        else:
            cx, cy = 0.5 * (obs[g, 9] + obs[g, 11]), 0.5 * (obs[g, 10] + obs[g, 12])
            hx, hy = 0.5 * (obs[g, 11] - obs[g, 9]), 0.5 * (obs[g, 12] - obs[g, 10])
            rad = math.sqrt(hx * hx + hy * hy)
        wx, wy = cx - px, cy - py
        slack = 1e-9 * (1.0 + rad + abs(wx) + abs(wy))
        if n0x * wx + n0y * wy > rad + slack or n1x * wx + n1y * wy > rad + slack:
            continue
        if math.sqrt(wx * wx + wy * wy) - rad > far + slack:
            continue
        qx, qy = projection_2d(obs, poly, g, px, py)
        nx, ny = qx - px, qy - py
        dist = math.hypot(nx, ny)
        if dist < seen:
            seen = dist
        if dist <= 0.0:
            inside = True
            continue
        # (one bin: the angle is only needed for a nearer return)
        if dist <= max_range and (bins > 1 or dist < out[0]):
            ang = math.atan2(ex * ny - ey * nx, ex * nx + ey * ny)
            if abs(ang) <= half_angle:
                b = min(max(int(math.floor((ang + half_angle) / width)), 0), bins - 1)
                if dist < out[b]:
                    out[b] = dist
        if bins == 1:
            t = min(ray_2d(obs, poly, g, px, py, rx0, ry0), ray_2d(obs, poly, g, px, py, rx1, ry1))
            if t <= max_range and t < out[0]:
                out[0] = t
            far = out[0]
            continue
        for e in range(bins + 1):
            t = ray_2d(obs, poly, g, px, py, edges[e, 0], edges[e, 1])
            if t <= max_range:
                if e > 0 and t < out[e - 1]:
                    out[e - 1] = t
                if e < bins and t < out[e]:
                    out[e] = t
        far = out[0]
        for b in range(1, bins):
            far = max(far, out[b])
    if inside:
        for b in range(bins):
            out[b] = 0.0
    return seen


@njit(cache=True)
def scan_batch_2d(obs, poly, slots, cells, items, slot_of, p, e, max_range, half_angle, bins, out):
    w = PackedArrays(obs, poly, slots, cells, items, False)
    scratch = np.empty(max(items.shape[0], 1), np.int64)
    edges = np.empty((bins + 1, 2))
    for r in range(p.shape[0]):
        scan_row_2d(
            w, slot_of[r], p[r, 0], p[r, 1], e[r, 0], e[r, 1], max_range, half_angle, bins, out[r], scratch, edges
        )


# ---------------------------------------------------------------------- grid building
@njit(cache=True)
def fill_grid(obs, base, n, nx, ny, ox, oy, cs, cells_out, items_out):
    """CSR rows of one slot: ``cells_out`` (nx * ny + 1,) row starts, ``items_out`` the local
    ids; returns the number of items written (``items_out`` must be large enough: see
    :func:`grid_item_count`)."""
    n_cells = int(nx) * int(ny)
    nyi = int(ny)
    counts = np.zeros(n_cells + 1, np.int64)
    for j in range(n):
        g = base + j
        i0x, i1x = _file_range(obs[g, 9], obs[g, 11], ox, cs, nx)
        i0y, i1y = _file_range(obs[g, 10], obs[g, 12], oy, cs, ny)
        for cx in range(i0x, i1x + 1):
            for cy in range(i0y, i1y + 1):
                counts[cx * nyi + cy + 1] += 1
    for c in range(n_cells):
        counts[c + 1] += counts[c]
    for c in range(n_cells + 1):
        cells_out[c] = counts[c]
    fill = counts[:n_cells].copy()
    for j in range(n):
        g = base + j
        i0x, i1x = _file_range(obs[g, 9], obs[g, 11], ox, cs, nx)
        i0y, i1y = _file_range(obs[g, 10], obs[g, 12], oy, cs, ny)
        for cx in range(i0x, i1x + 1):
            for cy in range(i0y, i1y + 1):
                c = cx * nyi + cy
                items_out[fill[c]] = j
                fill[c] += 1
    return counts[n_cells]


@njit(cache=True)
def grid_item_count(obs, base, n, nx, ny, ox, oy, cs):
    total = 0
    for j in range(n):
        g = base + j
        i0x, i1x = _file_range(obs[g, 9], obs[g, 11], ox, cs, nx)
        i0y, i1y = _file_range(obs[g, 10], obs[g, 12], oy, cs, ny)
        total += max(i1x - i0x + 1, 0) * max(i1y - i0y + 1, 0)
    return total


@njit(cache=True)
def rows_extent(obs):
    """(x_lo, y_lo, x_hi, y_hi): the union of the rows' x-y bounding boxes (columns 9:13); NaN
    in a box column propagates (numpy's min / max semantics)."""
    xlo, ylo, xhi, yhi = obs[0, 9], obs[0, 10], obs[0, 11], obs[0, 12]
    for i in range(1, obs.shape[0]):
        a, b, c, d = obs[i, 9], obs[i, 10], obs[i, 11], obs[i, 12]
        xlo = a if (a < xlo or a != a) and xlo == xlo else xlo
        ylo = b if (b < ylo or b != b) and ylo == ylo else ylo
        xhi = c if (c > xhi or c != c) and xhi == xhi else xhi
        yhi = d if (d > yhi or d != d) and yhi == yhi else yhi
    return xlo, ylo, xhi, yhi


@njit(cache=True)
def crowded(points, avoid, keep, idx):
    """The entries ``i`` of ``idx`` whose point ``points[i]`` lies closer than ``keep[i]`` (m,
    strictly) to some row of ``avoid`` (Euclidean, over the points' k coordinates)."""
    out = np.empty(len(idx), np.int64)
    m = 0
    for t in range(len(idx)):
        i = idx[t]
        r2 = keep[i] * keep[i]
        for a in range(avoid.shape[0]):
            d2 = 0.0
            for c in range(points.shape[1]):
                e = points[i, c] - avoid[a, c]
                d2 += e * e
            if d2 < r2:
                out[m] = i
                m += 1
                break
    return out[:m]


@njit(cache=True)
def pair_sdf(obs, poly, dim, points, out):
    """``out[i, k]``: signed distance from ``points[k]`` to obstacle ``i`` (every pair)."""
    for i in range(obs.shape[0]):
        for k in range(points.shape[0]):
            pz = points[k, 2] if dim == 3 else 0.0
            out[i, k] = sdf_any(obs, poly, i, dim, points[k, 0], points[k, 1], pz)


@njit(cache=True)
def fill_boxes(obs, poly):
    """Write the x-y bounding box columns (9:13) of every packed row from its kind and parameters.

    Returns -1, or the first row it could not fill: an unknown kind, or a polygon row whose
    index and vertex count do not name 3 to 8 vertices of ``poly`` (that row and the ones after
    it are left as they were; nothing outside ``poly`` is read)."""
    for i in range(obs.shape[0]):
        kf = obs[i, 0]
        k = int(kf) if kf == kf and abs(kf) < 1e9 else -1
        if k != kf or not (
            k == CIRCLE or k == SEGMENT or k == POLYGON or k == SPHERE or k == CAPSULE or k == CYLINDER or k == BOX
        ):
            return i
        if k == POLYGON:
            pf, cf = obs[i, 1], obs[i, 2]
            if not (
                pf >= 0.0
                and pf < poly.shape[0]
                and pf == np.floor(pf)
                and cf >= 3.0
                and cf <= poly.shape[1]
                and cf == np.floor(cf)
            ):
                return i
        if k == CIRCLE or k == SPHERE or k == CYLINDER:
            r = obs[i, 3] if k != SPHERE else obs[i, 4]
            xlo, ylo, xhi, yhi = obs[i, 1] - r, obs[i, 2] - r, obs[i, 1] + r, obs[i, 2] + r
        elif k == SEGMENT:
            r = obs[i, 5]
            xlo, xhi = min(obs[i, 1], obs[i, 3]) - r, max(obs[i, 1], obs[i, 3]) + r
            ylo, yhi = min(obs[i, 2], obs[i, 4]) - r, max(obs[i, 2], obs[i, 4]) + r
        elif k == CAPSULE:
            r = obs[i, 7]
            xlo, xhi = min(obs[i, 1], obs[i, 4]) - r, max(obs[i, 1], obs[i, 4]) + r
            ylo, yhi = min(obs[i, 2], obs[i, 5]) - r, max(obs[i, 2], obs[i, 5]) + r
        elif k == BOX:
            c, sn = abs(obs[i, 7]), abs(obs[i, 8])
            ex = c * obs[i, 4] + sn * obs[i, 5]
            ey = sn * obs[i, 4] + c * obs[i, 5]
            xlo, ylo, xhi, yhi = obs[i, 1] - ex, obs[i, 2] - ey, obs[i, 1] + ex, obs[i, 2] + ey
        else:
            pv = poly[int(obs[i, 1])]
            xlo, ylo, xhi, yhi = np.inf, np.inf, -np.inf, -np.inf
            for e in range(8):
                xlo, xhi = min(xlo, pv[e, 0]), max(xhi, pv[e, 0])
                ylo, yhi = min(ylo, pv[e, 1]), max(yhi, pv[e, 1])
        obs[i, 9], obs[i, 10], obs[i, 11], obs[i, 12] = xlo, ylo, xhi, yhi
    return -1
