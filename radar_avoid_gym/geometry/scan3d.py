"""The 3D radar scan over the packed world: grid walk plus the per-obstacle cone ranges.

The per-obstacle geometry (what a bin is in 3D, exactness: never a return from outside the
cone, never a range beyond the true one, within 0.5 mm) lives in
:mod:`radar_avoid_gym.geometry.cone3d` (``obstacle_range_3d``, ``ground_range_3d``). Here:
the x-y box of the cone (closed form), the grid walk, and an exact rejection of obstacles
farther than the range.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .compiled import PackedArrays, box_candidates_unique, sdf_3d
from .jit import borrowing

from .cone3d import REGION_LEN, WORK_LEN, fill_regions, ground_range_in, obstacle_range_in

#: The 3D scan is exact (:mod:`radar_avoid_gym.geometry.cone3d`), not the former ray-traced approximation.
EXACT = True


@borrowing
def cone_box(p, e, max_range, half_angle):
    """x-y box (xlo, ylo, xhi, yhi) holding the cone of apex p, unit axis e, ``max_range`` and
    ``half_angle``: the apex and the cap, whose x-y extent is bounded in closed form."""
    xlo, ylo, xhi, yhi = p[0], p[1], p[0], p[1]
    # a direction u within angle a of e has u_k <= cos(max(angle(e, +k) - a, 0)) and
    # u_k >= -cos(max(angle(e, -k) - a, 0)) (both attained); points of the cone within
    # max_range are t u with t in [0, max_range]
    for k in range(2):
        comp = e[k]
        ang = math.acos(min(max(comp, -1.0), 1.0))  # angle between e and +axis k
        hi = math.cos(max(ang - half_angle, 0.0))
        lo = -math.cos(max(math.pi - ang - half_angle, 0.0))
        # directions inside the cone at range t <= max_range: the coordinate spans t * [lo, hi]
        vmin = min(0.0, lo) * max_range
        vmax = max(0.0, hi) * max_range
        if k == 0:
            xlo, xhi = p[0] + vmin, p[0] + vmax
        else:
            ylo, yhi = p[1] + vmin, p[1] + vmax
    pad = 1e-9 * (1.0 + max_range)
    return xlo - pad, ylo - pad, xhi + pad, yhi + pad


def scan_work_len(bins: int) -> int:
    """Length of the float64 work space :func:`scan_row_3d` takes with ``bins`` bins."""
    return bins * REGION_LEN + WORK_LEN


@borrowing
def scan_row_3d(w, s, p, e, max_range, half_angle, bins, out, scratch, work):
    """Ranges (m) per bin of the cone at p (3,) with unit axis e (3,) in slot ``s`` of the world
    ``w`` (:class:`~.compiled.PackedArrays`), into ``out``. ``scratch``: int64 room for the slot's
    grid items; ``work``: float64 (:func:`scan_work_len`,), C-contiguous: the bins' regions,
    filled once for every obstacle of the scan, then the cone module's work space."""
    obs = w.obs
    for b in range(bins):
        out[b] = max_range
    regions = work[: bins * REGION_LEN]
    gjk = work[bins * REGION_LEN : bins * REGION_LEN + WORK_LEN]
    filled = False
    if int(w.slots[s, 1]) > 0:
        xlo, ylo, xhi, yhi = cone_box(p, e, max_range, half_angle)
        m = box_candidates_unique(w, s, xlo, ylo, xhi, yhi, scratch)
        for k in range(m):
            g = scratch[k]
            # exact rejection: nothing of an obstacle farther than max_range can be reported
            if sdf_3d(obs, g, p[0], p[1], p[2]) > max_range:
                continue
            if not filled:
                fill_regions(e, half_angle, bins, regions)
                filled = True
            obstacle_range_in(int(obs[g, 0]), obs[g, 1:9], p, max_range, bins, out, regions, gjk)
    if w.ground and p[2] <= max_range:
        if not filled:
            fill_regions(e, half_angle, bins, regions)
        ground_range_in(p, max_range, bins, out, regions)


@njit(cache=True)
def scan_batch_3d(obs, slots, cells, items, ground, slot_of, p, e, max_range, half_angle, bins, out):
    w = PackedArrays(obs, np.zeros((0, 8, 5)), slots, cells, items, ground)
    scratch = np.empty(max(items.shape[0], 1), np.int64)
    work = np.empty(bins * REGION_LEN + WORK_LEN)
    for r in range(p.shape[0]):
        scan_row_3d(w, slot_of[r], p[r], e[r], max_range, half_angle, bins, out[r], scratch, work)
