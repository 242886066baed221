"""The 3D radar scan over the packed world: grid walk plus the per-obstacle cone ranges.

The per-obstacle geometry (what a bin is in 3D, exactness) lives in
:mod:`radar_avoid_gym.geometry.cone3d` (``obstacle_range_3d``, ``ground_range_3d``); while
that module is absent the compiled approximation :mod:`radar_avoid_gym.geometry.cone_approx`
stands in with the same contract. :data:`EXACT` says which one is in use.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .compiled import box_candidates

try:  # the exact cone geometry
    from .cone3d import ground_range_3d, obstacle_range_3d

    EXACT = True
except ImportError:  # pragma: no cover - depends on the branch
    from .cone_approx import ground_range_3d, obstacle_range_3d

    EXACT = False


@njit(cache=True)
def cone_box(p, e, max_range, half_angle):
    """x-y box (xlo, ylo, xhi, yhi) holding the cone of apex p, unit axis e, ``max_range`` and
    ``half_angle``: the apex and the cap, whose x-y extent is bounded in closed form."""
    ca, sa = math.cos(half_angle), math.sin(half_angle)
    xlo, ylo, xhi, yhi = p[0], p[1], p[0], p[1]
    # the cap: the ball of radius max_range meets the cone in the spherical cap of directions
    # u with u.e >= cos a; the extreme of u_x over that cap is the x of the direction nearest to
    # +x (or -x): cos(max(angle(e, x) - a, 0)) ... bounded here by the rim and the axis point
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


@njit(cache=True)
def _sampled_cone_box(p, e, max_range, half_angle):
    """The stand-in's candidate box (as before the compiled core): apex, axis end and 16 rim
    points, padded. The approximation may report obstacles just outside the cone; this box
    decides which of those it sees, so it is kept as it was."""
    hx, hy = -e[1], e[0]
    n = math.sqrt(hx * hx + hy * hy)
    if n < 1e-9:
        hx, hy, hz = 0.0, 1.0, 0.0
    else:
        hx, hy, hz = hx / n, hy / n, 0.0
    ux, uy = e[1] * hz - e[2] * hy, e[2] * hx - e[0] * hz
    ca, sa = math.cos(half_angle), math.sin(half_angle)
    xlo = min(0.0, max_range * e[0])
    xhi = max(0.0, max_range * e[0])
    ylo = min(0.0, max_range * e[1])
    yhi = max(0.0, max_range * e[1])
    for k in range(16):
        phi = 2.0 * math.pi * k / 16.0
        c, sn = math.cos(phi), math.sin(phi)
        x = (ca * e[0] + sa * (c * hx + sn * ux)) * max_range
        y = (ca * e[1] + sa * (c * hy + sn * uy)) * max_range
        xlo, xhi, ylo, yhi = min(xlo, x), max(xhi, x), min(ylo, y), max(yhi, y)
    pad = max_range * (1.0 - ca) + max_range * sa * (1.0 - math.cos(math.pi / 16)) + 1e-9
    return p[0] + xlo - pad, p[1] + ylo - pad, p[0] + xhi + pad, p[1] + yhi + pad


@njit(cache=True)
def scan_row_3d(obs, slots, cells, items, ground, s, p, e, max_range, half_angle, bins, out, scratch):
    """Ranges (m) per bin of the cone at p (3,) with unit axis e (3,) in slot ``s``, into ``out``."""
    for b in range(bins):
        out[b] = max_range
    if int(slots[s, 1]) > 0:
        if EXACT:
            xlo, ylo, xhi, yhi = cone_box(p, e, max_range, half_angle)
        else:
            xlo, ylo, xhi, yhi = _sampled_cone_box(p, e, max_range, half_angle)
        m = box_candidates(slots, cells, items, obs, s, xlo, ylo, xhi, yhi, scratch)
        for k in range(m):
            g = scratch[k]
            obstacle_range_3d(int(obs[g, 0]), obs[g, 1:9], p, e, half_angle, max_range, bins, out)
    if ground:
        ground_range_3d(p, e, half_angle, max_range, bins, out)


@njit(cache=True)
def scan_batch_3d(obs, slots, cells, items, ground, slot_of, p, e, max_range, half_angle, bins, out):
    scratch = np.empty(obs.shape[0], np.int64)
    for r in range(p.shape[0]):
        scan_row_3d(obs, slots, cells, items, ground, slot_of[r], p[r], e[r], max_range, half_angle, bins, out[r], scratch)
