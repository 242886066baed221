"""Stand-in for the exact 3D cone module: the former ray-traced approximation, compiled.

Same contract as ``radar_avoid_gym.geometry.cone3d`` (``obstacle_range_3d``,
``ground_range_3d``), used only while that module is not there. Geometry (one bin: the
round cone; bins > 1: slices by the lateral angle psi = atan2(d.h, d.e), h = unit(z x e),
bin 0 the rightmost): an obstacle's nearest point inside the cone is exact; spheres and the
ground are exact with one bin; otherwise rays on the bins' boundaries stop where an obstacle
comes within c t of them (c about 0.067 at 40 deg), so a range is never beyond the true one
but a return may come from up to about 4 deg outside the cone.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .compiled import SPHERE, projection_3d

RING_RAYS = 32
TRACE_EPS = 1e-3
MAX_TRACE_STEPS = 64


@njit(cache=True)
def _frame(e):
    hx, hy = -e[1], e[0]  # z x e
    n = math.sqrt(hx * hx + hy * hy)
    if n < 1e-9:
        hx, hy, hz = 0.0, 1.0, 0.0
    else:
        hx, hy, hz = hx / n, hy / n, 0.0
    ux = e[1] * hz - e[2] * hy
    uy = e[2] * hx - e[0] * hz
    uz = e[0] * hy - e[1] * hx
    return hx, hy, hz, ux, uy, uz


@njit(cache=True)
def trace_rays(half_angle, bins):
    """Ray coefficients (K, 3) in the (e, h, u) frame, bin mask (K, bins), tolerance c."""
    a = half_angle
    width = 2.0 * a / bins
    ring_gap = 2.0 * math.pi / RING_RAYS  # azimuth step; the angular gap is computed below
    ring = np.empty((RING_RAYS, 3))
    for k in range(RING_RAYS):
        phi = k * ring_gap
        ring[k, 0], ring[k, 1], ring[k, 2] = math.cos(a), math.sin(a) * math.cos(phi), math.sin(a) * math.sin(phi)
    dot = ring[0, 0] * ring[1, 0] + ring[0, 1] * ring[1, 1] + ring[0, 2] * ring[1, 2]
    gap_ring = math.acos(min(max(dot, -1.0), 1.0))
    fans = np.zeros(bins, np.int64)
    etas = np.zeros(bins)
    total = RING_RAYS
    for k in range(1, bins):
        psi = -a + k * width
        eta_max = math.acos(min(max(math.cos(a) / math.cos(psi), -1.0), 1.0))
        fans[k] = int(math.ceil(2.0 * eta_max / gap_ring)) + 1
        etas[k] = eta_max
        total += fans[k]
    coef = np.empty((total, 3))
    mask = np.zeros((total, bins), np.bool_)
    gap = gap_ring
    for k in range(RING_RAYS):
        coef[k] = ring[k]
        psi = math.atan2(ring[k, 1], ring[k, 0])
        b = min(max(int(math.floor((psi + a) / width)), 0), bins - 1)
        mask[k, b] = True
    j = RING_RAYS
    for k in range(1, bins):
        psi = -a + k * width
        n_fan = fans[k]
        for i in range(n_fan):
            eta = -etas[k] + 2.0 * etas[k] * i / (n_fan - 1)
            coef[j, 0] = math.cos(eta) * math.cos(psi)
            coef[j, 1] = math.cos(eta) * math.sin(psi)
            coef[j, 2] = math.sin(eta)
            mask[j, k - 1] = True
            mask[j, k] = True
            j += 1
        gap = max(gap, 2.0 * etas[k] / (n_fan - 1))
    return coef, mask, 2.0 * math.sin(gap / 2.0)


@njit(cache=True)
def _bin_of(dx, dy, dz, e, hx, hy, hz, half_angle, bins):
    psi = math.atan2(dx * hx + dy * hy + dz * hz, dx * e[0] + dy * e[1] + dz * e[2])
    return min(max(int(math.floor((psi + half_angle) / (2.0 * half_angle / bins))), 0), bins - 1)


@njit(cache=True)
def obstacle_range_3d(kind, params, p, e, half_angle, max_range, bins, out):
    """out[b] = min(out[b], range of obstacle (kind, params) seen in bin b) (approximation, see module)."""
    row = np.zeros((1, 13))
    row[0, 0] = kind
    for k in range(8):
        row[0, 1 + k] = params[k]
    qx, qy, qz = projection_3d(row, 0, p[0], p[1], p[2])
    nx, ny, nz = qx - p[0], qy - p[1], qz - p[2]
    dist = math.sqrt(nx * nx + ny * ny + nz * nz)
    if dist <= 0.0:
        for b in range(bins):
            out[b] = 0.0
        return
    hx, hy, hz, ux, uy, uz = _frame(e)
    cos_a = math.cos(half_angle)
    in_cone = (nx * e[0] + ny * e[1] + nz * e[2]) / dist >= cos_a and dist <= max_range
    if in_cone:
        b = _bin_of(nx, ny, nz, e, hx, hy, hz, half_angle, bins)
        out[b] = min(out[b], dist)
        if bins == 1:
            return
    if bins == 1 and kind == SPHERE:
        # the generator in the plane of the axis and the centre
        cx, cy, cz, r = params[0] - p[0], params[1] - p[1], params[2] - p[2], params[3]
        along = cx * e[0] + cy * e[1] + cz * e[2]
        px_, py_, pz_ = cx - along * e[0], cy - along * e[1], cz - along * e[2]
        n = math.sqrt(px_ * px_ + py_ * py_ + pz_ * pz_)
        n = n if n > 1e-12 else 1.0
        sa = math.sin(half_angle)
        gx, gy, gz = cos_a * e[0] + sa * px_ / n, cos_a * e[1] + sa * py_ / n, cos_a * e[2] + sa * pz_ / n
        b_ = -(cx * gx + cy * gy + cz * gz)
        cc = cx * cx + cy * cy + cz * cz - r * r
        disc = b_ * b_ - cc
        sq = math.sqrt(max(disc, 0.0))
        if cc <= 0.0:
            t = 0.0
        elif disc >= 0.0 and -b_ + sq >= 0.0:
            t = max(-b_ - sq, 0.0)
        else:
            t = np.inf
        if t <= max_range:
            out[0] = min(out[0], t)
        return
    coef, mask, c = trace_rays(half_angle, bins)
    for k in range(coef.shape[0]):
        vx = coef[k, 0] * e[0] + coef[k, 1] * hx + coef[k, 2] * ux
        vy = coef[k, 0] * e[1] + coef[k, 1] * hy + coef[k, 2] * uy
        vz = coef[k, 0] * e[2] + coef[k, 1] * hz + coef[k, 2] * uz
        t = 0.0
        stop = np.inf
        for step in range(MAX_TRACE_STEPS + 1):
            if step == MAX_TRACE_STEPS:
                stop = t
                break
            x, y, z = p[0] + t * vx, p[1] + t * vy, p[2] + t * vz
            qx, qy, qz = projection_3d(row, 0, x, y, z)
            dx, dy, dz = x - qx, y - qy, z - qz
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            gval = d - c * t
            if gval <= TRACE_EPS:
                stop = t
                break
            slope = (dx * vx + dy * vy + dz * vz) / (d if d > 0.0 else 1.0) - c
            if slope >= 0.0:
                break
            t_next = t + gval / -slope
            if t_next > max_range:
                break
            t = t_next
        if stop <= max_range:
            for b in range(bins):
                if mask[k, b] and stop < out[b]:
                    out[b] = stop


@njit(cache=True)
def ground_range_3d(p, e, half_angle, max_range, bins, out):
    """The same for the solid half-space z <= 0."""
    z = p[2]
    if z <= 0.0:
        for b in range(bins):
            out[b] = 0.0
        return
    cos_a = math.cos(half_angle)
    if bins == 1:
        if -e[2] >= cos_a:
            if z <= max_range:
                out[0] = min(out[0], z)
            return
        # the steepest descending generator
        px_, py_, pz_ = e[2] * e[0], e[2] * e[1], -1.0 + e[2] * e[2]  # down - (e.down) e
        n = math.sqrt(px_ * px_ + py_ * py_ + pz_ * pz_)
        gz = cos_a * e[2] + (math.sin(half_angle) * pz_ / n if n > 1e-12 else 0.0)
        if gz < 0.0:
            t = z / -gz
            if t <= max_range:
                out[0] = min(out[0], t)
        return
    coef, mask, c = trace_rays(half_angle, bins)
    hx, hy, hz, ux, uy, uz = _frame(e)
    for k in range(coef.shape[0]):
        vz = coef[k, 0] * e[2] + coef[k, 1] * hz + coef[k, 2] * uz
        rise = c - vz
        if z <= TRACE_EPS:
            t = 0.0
        elif rise > 0.0:
            t = z / rise
        else:
            continue
        if t <= max_range:
            for b in range(bins):
                if mask[k, b] and t < out[b]:
                    out[b] = t
