"""The fused step: dynamics, swept collision, radar axis, scan, clearance, reward and observation
for B vehicles in one compiled call, in place over a packed state buffer.

State buffer ``state`` float64 (B, n_cols), columns named by :class:`StateLayout`; parameters
``params`` float64 (see :data:`PARAM_NAMES`); the world is the packed slot table
(:mod:`radar_avoid_gym.geometry.packed`), vehicle ``i`` in slot ``i``. World frame, metres,
seconds. The arithmetic is that of :mod:`radar_avoid_gym.dynamics`, :mod:`radar_avoid_gym.radar`
and :mod:`radar_avoid_gym.observation` (their numpy functions document it), in the same order,
so the single env, each sub-env of the vector env and the former numpy core agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..geometry.compiled import clearance_row, scan_row_2d, swept_row
from ..geometry.scan3d import scan_row_3d
from ..observation import ALTITUDE_SCALE, GOAL_DISTANCE_SCALE, ColumnLayout

PARAM_NAMES = (
    "v_max", "a_max", "tau_v", "dt", "radius", "r_max", "half_angle", "min_speed",
    "r_avoid", "goal_radius", "w_progress", "w_goal", "w_collision", "w_time", "w_proximity",
)
P = {n: k for k, n in enumerate(PARAM_NAMES)}

#: ``mode`` of :func:`core_kernel`: a step of every vehicle (``mask``: rows reset instead), or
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
            ("position", d), ("velocity", d), ("acceleration", d), ("axis", d), ("start", d), ("goal", d),
            ("ranges", b), ("true_ranges", b), ("center_clearance", 1), ("goal_distance", 1),
            ("reward", 1), ("progress", 1), ("time", 1), ("proximity", 1), ("goal_term", 1), ("collision_term", 1),
            ("collision", 1), ("success", 1), ("action_invalid", 1), ("terminated", 1),
        )



@njit(cache=True)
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


@njit(cache=True)
def _place(st, r, d, o_pos, o_vel, o_acc, o_axis, o_start, o_goal, o_gd):
    n = 0.0
    for k in range(d):
        st[r, o_pos + k] = st[r, o_start + k]
        st[r, o_vel + k] = 0.0
        st[r, o_acc + k] = 0.0
        t = st[r, o_goal + k] - st[r, o_start + k]
        n += t * t
    n = math.sqrt(n)
    for k in range(d):
        if n > 0.0:
            st[r, o_axis + k] = (st[r, o_goal + k] - st[r, o_start + k]) / n
        else:
            st[r, o_axis + k] = 1.0 if k == 0 else 0.0
    st[r, o_gd] = n


@njit(cache=True, inline='always')
def _sense_and_observe(st, r, d, bins, prm, offs, obs, poly, slots, cells, items, ground, out, scratch, edges, row, p, e):
    """Scan, clearance and observation of row ``r``. ``row`` (bins,), ``p``, ``e`` (3,): float64
    work space allocated once per kernel call (no array views or allocations per row)."""
    o_pos, o_vel, o_axis, o_goal, o_rng, o_true, o_cc = offs[0], offs[1], offs[3], offs[5], offs[6], offs[7], offs[8]
    r_max, half = prm[5], prm[6]
    px, py = st[r, o_pos], st[r, o_pos + 1]
    pz = st[r, o_pos + 2] if d == 3 else 0.0
    hint = np.inf
    if d == 2:
        hint = scan_row_2d(obs, poly, slots, cells, items, r, px, py, st[r, o_axis], st[r, o_axis + 1], r_max, half,
                           bins, row, scratch, edges)
    else:
        for k in range(3):
            p[k] = st[r, o_pos + k]
            e[k] = st[r, o_axis + k]
        scan_row_3d(obs, slots, cells, items, ground, r, p, e, r_max, half, bins, row, scratch)
    for b in range(bins):
        st[r, o_true + b] = row[b]
        st[r, o_rng + b] = row[b]
    st[r, o_cc] = clearance_row(obs, poly, slots, cells, items, ground, d, r, px, py, pz, r_max, hint)
    # the observation (observation.ObservationLayout.build)
    v_max = prm[0]
    j = 0
    for b in range(bins):
        out[r, j] = min(max(row[b] / r_max, 0.0), 1.0)
        j += 1
    for k in range(d):
        out[r, j] = st[r, o_axis + k]
        j += 1
    for k in range(d):
        out[r, j] = min(max(st[r, o_vel + k] / v_max, -1.0), 1.0)
        j += 1
    s = 0.0
    for k in range(d):
        t = st[r, o_goal + k] - st[r, o_pos + k]
        s += t * t
    dist = math.sqrt(s)
    for k in range(d):
        out[r, j] = (st[r, o_goal + k] - st[r, o_pos + k]) / dist if dist > 0.0 else 0.0
        j += 1
    out[r, j] = min(dist, GOAL_DISTANCE_SCALE) / GOAL_DISTANCE_SCALE
    j += 1
    if d == 3:
        out[r, j] = min(max(pz, 0.0), ALTITUDE_SCALE) / ALTITUDE_SCALE


@njit(cache=True)
def core_kernel(st, prm, offs, actions, mask, mode, out, obs, poly, slots, cells, items, ground):
    """One step of every row (``mode`` MODE_STEP; ``mask`` rows are reset instead) or the
    placement and sensing of the ``mask`` rows (MODE_PLACE). ``offs``: int64 column offsets
    [position, velocity, acceleration, axis, start, goal, ranges, true_ranges, center_clearance,
    goal_distance, reward, progress, time, proximity, goal_term, collision_term, collision,
    success, action_invalid, terminated, dim, bins]. ``out``: float32 observations (B, size)."""
    d, bins = offs[20], offs[21]
    o_pos, o_vel, o_acc, o_axis, o_start, o_goal = offs[0], offs[1], offs[2], offs[3], offs[4], offs[5]
    o_cc, o_gd = offs[8], offs[9]
    scratch = np.empty(max(items.shape[0], 1), np.int64)
    edges = np.empty((bins + 1, 2))
    row = np.empty(bins)
    pbuf = np.empty(3)
    ebuf = np.empty(3)
    v_max, a_max, tau_v, dt, radius = prm[0], prm[1], prm[2], prm[3], prm[4]
    min_speed, r_avoid, goal_radius = prm[7], prm[8], prm[9]
    old = np.empty(d)
    vc = np.empty(d)
    acc = np.empty(d)
    vn = np.empty(d)
    xn = np.empty(d)
    for r in range(st.shape[0]):
        dist = prev = 0.0
        collision = invalid = resetting = False
        if mode == MODE_PLACE:
            if not mask[r]:
                continue
            _place(st, r, d, o_pos, o_vel, o_acc, o_axis, o_start, o_goal, o_gd)
        else:
            resetting = mask[r]
            # 1. action -> velocity command (non-finite rows: the zero command)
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
                vc[k] = v_max * vc[k]
            # 2. tracking_step: sat(v_cmd, v_max) -> acceleration loop -> integration
            _saturate(vc, d, v_max)
            for k in range(d):
                acc[k] = (vc[k] - st[r, o_vel + k]) / tau_v
            _saturate(acc, d, a_max)
            for k in range(d):
                vn[k] = st[r, o_vel + k] + acc[k] * dt
            _saturate(vn, d, v_max)
            for k in range(d):
                old[k] = st[r, o_pos + k]
                xn[k] = old[k] + (st[r, o_vel + k] + vn[k]) * (dt / 2.0)
            # 3. swept collision where the last clearance leaves room for a contact
            collision = False
            if not resetting:
                s = 0.0
                for k in range(d):
                    s += (xn[k] - old[k]) * (xn[k] - old[k])
                if st[r, o_cc] - radius <= math.sqrt(s) + 1e-9:
                    hit, frac = swept_row(obs, poly, slots, cells, items, ground, d, r, old, xn, radius, scratch)
                    if hit:
                        for k in range(d):
                            xn[k] = old[k] + frac * (xn[k] - old[k])
                            vn[k] = 0.0
                        collision = True
            else:
                invalid = False
            for k in range(d):
                st[r, o_pos + k] = xn[k]
                st[r, o_vel + k] = vn[k]
                st[r, o_acc + k] = acc[k]
            # 4. the radar axis follows the velocity above min_speed
            s = 0.0
            for k in range(d):
                s += vn[k] * vn[k]
            speed = math.sqrt(s)
            if speed >= min_speed:
                for k in range(d):
                    st[r, o_axis + k] = vn[k] / speed
            # 5. goal distance (a reset row is placed back at its start: no progress)
            prev = st[r, o_gd]
            s = 0.0
            for k in range(d):
                t = st[r, o_goal + k] - xn[k]
                s += t * t
            dist = math.sqrt(s)
            st[r, o_gd] = dist
            if resetting:
                _place(st, r, d, o_pos, o_vel, o_acc, o_axis, o_start, o_goal, o_gd)
                dist = st[r, o_gd]
                prev = dist
        # 6. sensing and the observation (one call site: it is inlined once)
        _sense_and_observe(st, r, d, bins, prm, offs, obs, poly, slots, cells, items, ground, out, scratch, edges, row, pbuf, ebuf)
        if mode == MODE_PLACE:
            continue
        # 7. reward terms and termination
        success = dist <= goal_radius and not collision and not resetting
        clear = st[r, o_cc] - radius
        if r_avoid > 0.0 and not resetting:
            intrusion = min(max((r_avoid - clear) / r_avoid, 0.0), 1.0)
        else:
            intrusion = 0.0
        t_progress = prm[10] * (prev - dist)
        t_time = 0.0 if resetting else prm[13]
        t_prox = prm[14] * intrusion
        t_goal = prm[11] * (1.0 if success else 0.0)
        t_coll = prm[12] * (1.0 if collision else 0.0)
        st[r, offs[10]] = t_progress + t_time + t_prox + t_goal + t_coll
        st[r, offs[11]] = t_progress
        st[r, offs[12]] = t_time
        st[r, offs[13]] = t_prox
        st[r, offs[14]] = t_goal
        st[r, offs[15]] = t_coll
        st[r, offs[16]] = 1.0 if collision else 0.0
        st[r, offs[17]] = 1.0 if success else 0.0
        st[r, offs[18]] = 1.0 if invalid else 0.0
        st[r, offs[19]] = 1.0 if (collision or success) else 0.0
