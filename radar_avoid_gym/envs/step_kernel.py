"""The fused step: dynamics, swept collision, radar axis, scan, clearance, reward and observation
for B vehicles in one compiled call, in place over a packed state buffer.

State buffer ``state`` float64 (B, n_cols), columns named by :class:`StateLayout` and handed to
the kernel as :class:`Columns` (each field's first column, by name); parameters as
:class:`Params` (by name); the static world as :class:`PackedArrays` (the packed slot table of
:mod:`radar_avoid_gym.geometry.packed`, vehicle ``i`` in slot ``i``) and everything that moves as
:class:`~radar_avoid_gym.geometry.moving.DynamicArrays` (moving obstacles and, where several
vehicles share a field, their bodies; vehicle ``i`` in group ``group_of[i]``). World frame,
metres, seconds. The arithmetic is that of :mod:`radar_avoid_gym.dynamics`,
:mod:`radar_avoid_gym.radar` and :mod:`radar_avoid_gym.observation` (their numpy functions
document it), in the same order, so the single env, each sub-env of the vector env and the
former numpy core agree.

Named tuples rather than index constants: numba compiles a field read ``c.goal`` to the same
load as ``offs[5]``, the layout is generated once from :class:`StateLayout`, and inserting a
state field changes no kernel line (a module-level constant per column would have to be kept in
step with the layout by hand).

A step runs in stages, each a function found by name and inlined by the compiler:
:func:`track` (action to velocity command, tracking loop, integration), :func:`collide_static`
(swept test against the static grid), the moving obstacles' motion and their grids
(:mod:`radar_avoid_gym.geometry.moving`), :func:`collide_moving` (swept test in relative
motion), :func:`commit` (new state, radar axis, goal distance, autoreset placement),
:func:`sense` (scan and clearance), :func:`observe` and :func:`reward`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import overload
from numba.np.unsafe.ndarray import to_fixed_tuple

from ..geometry import moving as MV
from ..geometry.compiled import CONTACT_TOLERANCE, PackedArrays, clearance_row, scan_row_2d, swept_row
from ..geometry.cone3d import REGION_LEN, WORK_LEN
from ..geometry.scan3d import scan_row_3d
from ..geometry.jit import borrowing, c_view
from ..observation import ALTITUDE_SCALE, GOAL_DISTANCE_SCALE, ColumnLayout


class Params(NamedTuple):
    """The kernel's parameters (m, s, rad, reward weights), read by name."""

    v_max: float
    a_max: float
    tau_v: float
    dt: float
    radius: float
    r_max: float
    half_angle: float
    min_speed: float
    r_avoid: float
    goal_radius: float
    w_progress: float
    w_goal: float
    w_collision: float
    w_time: float
    w_proximity: float


PARAM_NAMES = Params._fields
N_PARAMS = len(PARAM_NAMES)

#: ``mode`` of :func:`core_kernel`: a step of every live vehicle (``mask``: rows reset instead), or
#: only placing the ``mask`` rows at their start and sensing them.
MODE_STEP = 0
MODE_PLACE = 1


@dataclass(frozen=True)
class StateLayout(ColumnLayout):
    """Named column ranges of the state buffer of a ``dim``-D core with ``bins`` radar bins."""

    dim: int
    bins: int

    @property
    def fields(self) -> tuple[tuple[str, int], ...]:
        d, b = self.dim, self.bins
        return (
            ("position", d),
            ("velocity", d),
            ("acceleration", d),
            ("axis", d),
            ("start", d),
            ("goal", d),
            ("ranges", b),
            ("true_ranges", b),
            ("center_clearance", 1),
            ("goal_distance", 1),
            ("reward", 1),
            ("progress", 1),
            ("time", 1),
            ("proximity", 1),
            ("goal_term", 1),
            ("collision_term", 1),
            ("collision", 1),
            ("success", 1),
            ("action_invalid", 1),
            ("terminated", 1),
        )

    def columns(self) -> "Columns":
        """The first column of every field, and ``dim`` and ``bins``, as the kernel reads them."""
        sl = self.slices
        return Columns._make((*(sl[n].start for n in Columns._fields[:-2]), self.dim, self.bins))


class Columns(NamedTuple):
    """First state column of each :class:`StateLayout` field (same names, same order), then the
    dimension and the bin count."""

    position: int
    velocity: int
    acceleration: int
    axis: int
    start: int
    goal: int
    ranges: int
    true_ranges: int
    center_clearance: int
    goal_distance: int
    reward: int
    progress: int
    time: int
    proximity: int
    goal_term: int
    collision_term: int
    collision: int
    success: int
    action_invalid: int
    terminated: int
    dim: int
    bins: int


N_COLUMNS = len(Columns._fields)
assert Columns._fields[:-2] == tuple(n for n, _ in StateLayout(2, 1).fields), "Columns must follow StateLayout"


def params_of(a: np.ndarray) -> Params:
    """:class:`Params` from the float64 array of its fields in order (pure Python; compiled below)."""
    return Params(*(float(x) for x in a))


def columns_of(a: np.ndarray) -> Columns:
    """:class:`Columns` from the int64 array of its fields in order (pure Python; compiled below)."""
    return Columns(*(int(x) for x in a))


@overload(params_of)
def _params_of_compiled(a):
    return lambda a: Params(*to_fixed_tuple(a, N_PARAMS))


@overload(columns_of)
def _columns_of_compiled(a):
    return lambda a: Columns(*to_fixed_tuple(a, N_COLUMNS))


class Work(NamedTuple):
    """Per-vehicle work space of a step: views of one (B, :data:`WORK_COLS`) array the core keeps."""

    old: np.ndarray  #: (B, 3) position before the step
    xn: np.ndarray  #: (B, 3) position after it
    vn: np.ndarray  #: (B, 3) velocity after it
    acc: np.ndarray  #: (B, 3) acceleration of it
    prev: np.ndarray  #: (B,) goal distance before
    dist: np.ndarray  #: (B,) goal distance after
    invalid: np.ndarray  #: (B,) 1.0: a non-finite action
    collision: np.ndarray  #: (B,) 1.0: a contact


#: Width of the work array behind :class:`Work`.
WORK_COLS = 16


def new_work(b: int) -> np.ndarray:
    """The (B, WORK_COLS) work array of :class:`Work`."""
    return np.zeros((b, WORK_COLS))


@njit(cache=True, inline="always")
def work_views(a):
    return Work(a[:, 0:3], a[:, 3:6], a[:, 6:9], a[:, 9:12], a[:, 12], a[:, 13], a[:, 14], a[:, 15])


@borrowing
def _saturate(x, d, limit):
    """Scale ``x[:d]`` (finite entries) down to Euclidean norm ``limit`` if it is longer.

    When the sum of squares overflows (entries above about 1.3e154), ``x`` is first divided by
    its largest magnitude, so even entries near DBL_MAX keep their direction and saturate to
    ``limit`` instead of reading as an infinite norm (which would scale them to zero)."""
    s = 0.0
    for k in range(d):
        s += x[k] * x[k]
    if math.isfinite(s):
        n = math.sqrt(s)
        if n > limit:
            f = limit / n
            for k in range(d):
                x[k] = x[k] * f
        return
    big = 0.0
    for k in range(d):
        big = max(big, abs(x[k]))
    s = 0.0
    for k in range(d):
        x[k] = x[k] / big
        s += x[k] * x[k]
    f = limit / math.sqrt(s)  # the scaled norm is in [1, sqrt(d)]: no overflow, no underflow
    for k in range(d):
        x[k] = x[k] * f


@borrowing
def place(st, r, c):
    """Row ``r`` at rest at its start, radar axis towards the goal (+x when they coincide)."""
    d = c.dim
    n = 0.0
    for k in range(d):
        st[r, c.position + k] = st[r, c.start + k]
        st[r, c.velocity + k] = 0.0
        st[r, c.acceleration + k] = 0.0
        t = st[r, c.goal + k] - st[r, c.start + k]
        n += t * t
    n = math.sqrt(n)
    for k in range(d):
        if n > 0.0:
            st[r, c.axis + k] = (st[r, c.goal + k] - st[r, c.start + k]) / n
        else:
            st[r, c.axis + k] = 1.0 if k == 0 else 0.0
    st[r, c.goal_distance] = n


@njit(cache=True, inline="always")
def track(st, r, c, prm, actions, w, vc):
    """Action -> velocity command (non-finite rows: the zero command) -> sat(v_cmd, v_max) ->
    acceleration loop -> limited double integrator; into ``w.old``, ``w.xn``, ``w.vn``, ``w.acc``
    and ``w.invalid`` of row ``r``. ``vc``: (3,) work space."""
    d = c.dim
    invalid = False
    for k in range(d):
        a = actions[r, k]
        vc[k] = a
        if not math.isfinite(a):
            invalid = True
    if invalid:
        for k in range(d):
            vc[k] = 0.0
    _saturate(vc, d, 1.0)
    for k in range(d):
        vc[k] = prm.v_max * vc[k]
    _saturate(vc, d, prm.v_max)
    acc, vn, xn, old = w.acc[r], w.vn[r], w.xn[r], w.old[r]
    for k in range(d):
        acc[k] = (vc[k] - st[r, c.velocity + k]) / prm.tau_v
    _saturate(acc, d, prm.a_max)
    for k in range(d):
        vn[k] = st[r, c.velocity + k] + acc[k] * prm.dt
    _saturate(vn, d, prm.v_max)
    for k in range(d):
        old[k] = st[r, c.position + k]
        xn[k] = old[k] + (st[r, c.velocity + k] + vn[k]) * (prm.dt / 2.0)
    w.invalid[r] = 1.0 if invalid else 0.0
    w.collision[r] = 0.0


@njit(cache=True, inline="always")
def may_touch(st, r, c, prm, w, reach):
    """Whether row ``r``'s step can reach a contact: its last clearance (metres to the nearest
    obstacle at the last sensing) leaves no more room than the step's length plus ``reach``,
    the farthest the obstacles it is tested against have moved since (0: static ones). The
    distance to a shape that translates is 1-Lipschitz in both poses, so a row that fails this
    test cannot come within ``radius + CONTACT_TOLERANCE`` of any of them."""
    s = 0.0
    for k in range(c.dim):
        s += (w.xn[r, k] - w.old[r, k]) * (w.xn[r, k] - w.old[r, k])
    return st[r, c.center_clearance] - prm.radius - CONTACT_TOLERANCE <= math.sqrt(s) + reach + 1e-9


@njit(cache=True, inline="always")
def collide_static(world, st, r, c, prm, w, scratch):
    """Swept test of row ``r``'s step against the static field, where the last clearance leaves
    room for a contact; on contact the row stops at the contact point with zero velocity."""
    d = c.dim
    old, xn, vn = w.old[r], w.xn[r], w.vn[r]
    if may_touch(st, r, c, prm, w, 0.0):
        hit, frac = swept_row(world, d, r, old, xn, prm.radius, scratch)
        if hit:
            for k in range(d):
                xn[k] = old[k] + frac * (xn[k] - old[k])
                vn[k] = 0.0
            w.collision[r] = 1.0


@njit(cache=True, inline="always")
def collide_moving(dyn, st, r, c, prm, w, n_movers, dscratch):
    """Swept test of row ``r``'s (possibly shortened) step against its group's moving rows in
    relative motion (its own body skipped), where the last clearance and the group's reach
    leave room for a contact; on contact the row stops at the contact point."""
    d = c.dim
    old, xn, vn = w.old[r], w.xn[r], w.vn[r]
    g = dyn.group_of[r]
    if not may_touch(st, r, c, prm, w, dyn.groups[g, MV.G_REACH]):
        return
    own = n_movers + r if dyn.shared[g] else -1
    frac, _ = MV.swept_dynamic_row(dyn, g, d, old, xn, prm.radius, own, dscratch)
    if frac <= 1.0:
        for k in range(d):
            xn[k] = old[k] + frac * (xn[k] - old[k])
            vn[k] = 0.0
        w.collision[r] = 1.0


@njit(cache=True, inline="always")
def commit(st, r, c, prm, w, resetting):
    """Write the new position, velocity and acceleration; the radar axis follows the velocity
    above ``min_speed``; the goal distance; a resetting row is placed back at its start (no
    progress, no events)."""
    d = c.dim
    xn, vn, acc = w.xn[r], w.vn[r], w.acc[r]
    for k in range(d):
        st[r, c.position + k] = xn[k]
        st[r, c.velocity + k] = vn[k]
        st[r, c.acceleration + k] = acc[k]
    s = 0.0
    for k in range(d):
        s += vn[k] * vn[k]
    speed = math.sqrt(s)
    if speed >= prm.min_speed:
        for k in range(d):
            st[r, c.axis + k] = vn[k] / speed
    prev = st[r, c.goal_distance]
    s = 0.0
    for k in range(d):
        t = st[r, c.goal + k] - xn[k]
        s += t * t
    dist = math.sqrt(s)
    st[r, c.goal_distance] = dist
    if resetting:
        place(st, r, c)
        dist = st[r, c.goal_distance]
        prev = dist
        w.invalid[r] = 0.0
        w.collision[r] = 0.0
    w.prev[r] = prev
    w.dist[r] = dist


@njit(cache=True, inline="always")
def sense(world, dyn, st, r, c, prm, n_movers, scratch, dscratch, edges, row, row2, p, e, cwork):
    """Radar scan (static field, then the moving rows of the row's group with its own body
    hidden; per bin the nearer) and clearance of row ``r``, into its ``ranges``,
    ``true_ranges`` and ``center_clearance``; ``row`` keeps the ranges for :func:`observe`."""
    d, bins = c.dim, c.bins
    r_max, half = prm.r_max, prm.half_angle
    px, py = st[r, c.position], st[r, c.position + 1]
    pz = st[r, c.position + 2] if d == 3 else 0.0
    for k in range(d):
        p[k] = st[r, c.position + k]
        e[k] = st[r, c.axis + k]
    hint = np.inf
    if d == 2:
        hint = scan_row_2d(world, r, px, py, e[0], e[1], r_max, half, bins, row, scratch, edges)
    else:
        scan_row_3d(world, r, p, e, r_max, half, bins, row, scratch, cwork)
    cc = clearance_row(world, d, r, px, py, pz, r_max, hint)
    if dyn is not None:
        g = dyn.group_of[r]
        if int(dyn.slots[g, 1]) > 0:
            own = n_movers + r
            hidden = dyn.shared[g]
            x9 = MV.hide_row(dyn.obs, own) if hidden else 0.0
            dw = MV.world_of(dyn)
            dhint = np.inf
            if d == 2:
                dhint = scan_row_2d(dw, g, px, py, e[0], e[1], r_max, half, bins, row2, dscratch, edges)
            else:
                scan_row_3d(dw, g, p, e, r_max, half, bins, row2, dscratch, cwork)
            for b in range(bins):
                row[b] = min(row[b], row2[b])
            cc = min(cc, clearance_row(dw, d, g, px, py, pz, r_max, dhint))
            if hidden:
                MV.show_row(dyn.obs, own, x9)
    for b in range(bins):
        st[r, c.true_ranges + b] = row[b]
        st[r, c.ranges + b] = row[b]
    st[r, c.center_clearance] = cc


@njit(cache=True, inline="always")
def observe(st, r, c, prm, out, row):
    """Row ``r``'s observation (:meth:`radar_avoid_gym.observation.ObservationLayout.build`)."""
    d, bins = c.dim, c.bins
    j = 0
    for b in range(bins):
        out[r, j] = min(max(row[b] / prm.r_max, 0.0), 1.0)
        j += 1
    for k in range(d):
        out[r, j] = st[r, c.axis + k]
        j += 1
    for k in range(d):
        out[r, j] = min(max(st[r, c.velocity + k] / prm.v_max, -1.0), 1.0)
        j += 1
    s = 0.0
    for k in range(d):
        t = st[r, c.goal + k] - st[r, c.position + k]
        s += t * t
    dist = math.sqrt(s)
    for k in range(d):
        out[r, j] = (st[r, c.goal + k] - st[r, c.position + k]) / dist if dist > 0.0 else 0.0
        j += 1
    out[r, j] = min(dist, GOAL_DISTANCE_SCALE) / GOAL_DISTANCE_SCALE
    j += 1
    if d == 3:
        out[r, j] = min(max(st[r, c.position + 2], 0.0), ALTITUDE_SCALE) / ALTITUDE_SCALE


@njit(cache=True, inline="always")
def reward(st, r, c, prm, w, resetting):
    """Reward terms and termination of row ``r``'s step."""
    dist, prev = w.dist[r], w.prev[r]
    collision, invalid = w.collision[r] > 0.5, w.invalid[r] > 0.5
    success = dist <= prm.goal_radius and not collision and not resetting
    clear = st[r, c.center_clearance] - prm.radius
    if prm.r_avoid > 0.0 and not resetting:
        intrusion = min(max((prm.r_avoid - clear) / prm.r_avoid, 0.0), 1.0)
    else:
        intrusion = 0.0
    t_progress = prm.w_progress * (prev - dist)
    t_time = 0.0 if resetting else prm.w_time
    t_prox = prm.w_proximity * intrusion
    t_goal = prm.w_goal * (1.0 if success else 0.0)
    t_coll = prm.w_collision * (1.0 if collision else 0.0)
    st[r, c.reward] = t_progress + t_time + t_prox + t_goal + t_coll
    st[r, c.progress] = t_progress
    st[r, c.time] = t_time
    st[r, c.proximity] = t_prox
    st[r, c.goal_term] = t_goal
    st[r, c.collision_term] = t_coll
    st[r, c.collision] = 1.0 if collision else 0.0
    st[r, c.success] = 1.0 if success else 0.0
    st[r, c.action_invalid] = 1.0 if invalid else 0.0
    st[r, c.terminated] = 1.0 if (collision or success) else 0.0


@borrowing
def place_bodies(dyn, st, c, prm, w, live, n_movers, moved):
    """Write the body row of every live vehicle of a shared group at its position now; with
    ``moved`` its box also holds ``w.old`` and ``src``/``disp`` describe the step, else the
    body is at rest."""
    d = c.dim
    for r in range(st.shape[0]):
        g = dyn.group_of[r]
        if not (live[r] and dyn.shared[g]):
            continue
        m = n_movers + r
        x, y = st[r, c.position], st[r, c.position + 1]
        z = st[r, c.position + 2] if d == 3 else 0.0
        dx = dy = 0.0
        for k in range(3):
            dyn.src[m, k] = st[r, c.position + k] if k < d else 0.0
            dyn.disp[m, k] = 0.0
        if moved:
            step = 0.0
            for k in range(d):
                dyn.src[m, k] = w.old[r, k]
                dyn.disp[m, k] = w.xn[r, k] - w.old[r, k]
                step += dyn.disp[m, k] * dyn.disp[m, k]
            dyn.groups[g, MV.G_REACH] = max(dyn.groups[g, MV.G_REACH], math.sqrt(step))
            x, y = w.xn[r, 0], w.xn[r, 1]
            z = w.xn[r, 2] if d == 3 else 0.0
            dx, dy = dyn.disp[m, 0], dyn.disp[m, 1]
        MV.body_row(dyn.obs, m, d, x, y, z, prm.radius, dx, dy)


@borrowing
def rebuild_grids(dyn, live, n_movers, shared_only):
    """Rebuild the grid of every group holding moving rows (``shared_only``: of the shared ones)."""
    for g in range(dyn.groups.shape[0]):
        if shared_only and not dyn.shared[g]:
            continue
        if int(dyn.groups[g, MV.G_MV_COUNT]) > 0 or dyn.shared[g] or int(dyn.slots[g, 1]) > 0:
            MV.rebuild_grid(dyn, g, live, n_movers)


@njit(cache=True)
def core_kernel(obs, poly, slots, cells, items, ground, dyn_t, st, prm_a, cols_a, actions, mask, live, mode, out, work):
    """One step of every live row (``mode`` MODE_STEP; ``mask`` rows are reset instead) or the
    placement and sensing of the ``mask`` rows (MODE_PLACE).

    The named structures arrive as their fields, in their order, and are named here (numba
    unboxes arrays and plain tuples in C but a NamedTuple through Python attribute reads, 4 us a
    call; a tuple of 15 floats costs 0.7 us, an array 0.1 us): the static world's arrays (:class:`PackedArrays`);
    ``dyn_t`` the buffers behind :class:`~radar_avoid_gym.geometry.moving.DynamicArrays` (float,
    int, sizes: :func:`~radar_avoid_gym.geometry.moving.unpack`), or None when nothing moves (the compiler then drops every moving stage); ``prm_a``
    float64 and ``cols_a`` int64 arrays of the :class:`Params` and :class:`Columns` fields.
    ``live`` (B,) bool: rows not live are left as they are (and their bodies leave their group);
    ``out``: float32 observations (B, size); ``work``: see :class:`Work`."""
    world = PackedArrays(obs, poly, slots, cells, items, ground)
    if dyn_t is None:
        dyn = None
    else:
        dyn = MV.unpack(dyn_t[0], dyn_t[1], dyn_t[2])
    prm = params_of(prm_a)
    c = columns_of(cols_a)
    w = work_views(work)
    bins = c.bins
    # the work space: one int and one float allocation (each allocation costs ~0.05 us)
    n_s = max(world.items.shape[0], 1)
    n_d = max(dyn.items.shape[0], 1) if dyn is not None else 0
    ispace = np.empty(n_s + n_d, np.int64)
    fspace = np.empty(2 * (bins + 1) + 2 * bins + 9 + bins * REGION_LEN + WORK_LEN)
    step_rows(world, dyn, st, prm, c, w, actions, mask, live, mode, out, ispace, fspace)


@borrowing
def step_rows(world, dyn, st, prm, c, w, actions, mask, live, mode, out, ispace, fspace):
    """The body of :func:`core_kernel` over the work space ``ispace`` (int64: the static and the
    moving grid queries' candidates) and ``fspace`` (float64: the scan's bin edges and rows, the
    position, axis and command buffers, the 3D cone's work space), compiled without reference counting: it allocates
    nothing and returns nothing, so every array it sees is borrowed from its caller (numba
    otherwise counts each view and each array of a structure passed on: :mod:`radar_avoid_gym.geometry.jit`)."""
    d, bins = c.dim, c.bins
    b_rows = st.shape[0]
    n_movers = dyn.local.shape[0] if dyn is not None else 0
    n_s = max(world.items.shape[0], 1)
    scratch = ispace[:n_s]
    edges = c_view(fspace[: 2 * (bins + 1)], (bins + 1, 2))
    o = 2 * (bins + 1)
    row = fspace[o : o + bins]
    if dyn is None:  # (never used then: the moving stages are compiled out)
        dscratch, row2 = scratch, row
    else:
        dscratch, row2 = ispace[n_s:], fspace[o + bins : o + 2 * bins]
    o += 2 * bins
    pbuf = fspace[o : o + 3]
    ebuf = fspace[o + 3 : o + 6]
    vc = fspace[o + 6 : o + 9]
    cwork = fspace[o + 9 : o + 9 + bins * REGION_LEN + WORK_LEN]
    # bodies count only in a shared group: without one, no body is placed and no grid rebuilt for them
    any_shared = False
    if dyn is not None:
        for g in range(dyn.shared.shape[0]):
            any_shared = any_shared or dyn.shared[g] != 0
    if mode == MODE_PLACE:  # (a row not live is placed and sensed too, but has no body)
        for r in range(b_rows):
            if mask[r]:
                place(st, r, c)
                if dyn is not None:  # (the others of its group were sensed before it moved here)
                    dyn.groups[dyn.group_of[r], MV.G_REACH] = np.inf
        if dyn is not None:
            if any_shared:
                place_bodies(dyn, st, c, prm, w, live, n_movers, False)
            rebuild_grids(dyn, live, n_movers, False)
        for r in range(b_rows):
            if mask[r]:
                sense(world, dyn, st, r, c, prm, n_movers, scratch, dscratch, edges, row, row2, pbuf, ebuf, cwork)
                observe(st, r, c, prm, out, row)
        return
    if dyn is not None:
        # the moving obstacles move first (a group being reset keeps its fresh start)
        for g in range(dyn.groups.shape[0]):
            if int(dyn.groups[g, MV.G_MV_COUNT]) == 0:
                continue
            fresh = False
            for j in range(dyn.member_start[g], dyn.member_start[g + 1]):
                fresh = fresh or mask[dyn.members[j]]
            if not fresh:
                MV.advance_group(dyn, g, d, prm.dt)
    for r in range(b_rows):
        if live[r]:
            track(st, r, c, prm, actions, w, vc)
            if not mask[r]:
                collide_static(world, st, r, c, prm, w, scratch)
    if dyn is not None:
        if any_shared:
            place_bodies(dyn, st, c, prm, w, live, n_movers, True)
        rebuild_grids(dyn, live, n_movers, False)
        for r in range(b_rows):
            if live[r] and not mask[r]:
                collide_moving(dyn, st, r, c, prm, w, n_movers, dscratch)
    for r in range(b_rows):
        if live[r]:
            commit(st, r, c, prm, w, mask[r])
    if dyn is not None and any_shared:
        place_bodies(dyn, st, c, prm, w, live, n_movers, False)
        rebuild_grids(dyn, live, n_movers, True)
    for r in range(b_rows):
        if live[r]:
            sense(world, dyn, st, r, c, prm, n_movers, scratch, dscratch, edges, row, row2, pbuf, ebuf, cwork)
            observe(st, r, c, prm, out, row)
            reward(st, r, c, prm, w, mask[r])
    if dyn is not None:  # every live row has now sensed every group at its pose
        for g in range(dyn.groups.shape[0]):
            dyn.groups[g, MV.G_REACH] = 0.0
