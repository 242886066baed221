"""Exact 3D radar: the nearest point of an obstacle inside a bin of the radar cone.

Conventions
-----------
World frame, metres, radians. The radar sits at ``p`` (float64[3]) with unit axis ``e``
(float64[3]); ``half_angle`` alpha is half the full field of view, in (0, pi/2); the
radar frame completes ``e`` with h = unit(z x e) (left of the axis; h = y when the axis
is vertical, |e_x|, |e_y| within 1e-9 of 0, as in :mod:`.scan`) and u = e x h.

Bins (``bins >= 1``) are the lateral slices of the 2D radar carried to 3D: bin b is the
closed set of points x (relative to ``p``) with angle(x, e) <= alpha and lateral angle
psi = atan2(x.h, x.e) in [psi_b, psi_{b+1}], psi_k = -alpha + k * 2 alpha / bins. Bin 0
is the rightmost slice (most clockwise seen from above when the axis is level), bin
``bins - 1`` the leftmost; with one bin it is the whole round cone. Each bin is the round
cone cut by two planes through the apex that contain u (the plane between bins k - 1 and
k has normal n_k = -sin(psi_k) e + cos(psi_k) h); a point on that plane belongs to both
bins. Every bin is a closed convex cone.

Contract (numba ``@njit(cache=True)``, serial, callable from njit code and from Python)
-------------------------------------------------------------------------------------
Obstacles are a kind code and a float64 parameter row of length 8 (unused entries 0):

=============  =====  =============================================
kind           code   params
=============  =====  =============================================
``SPHERE``     0      [cx, cy, cz, r]
``CAPSULE``    1      [ax, ay, az, bx, by, bz, r]  (a segment when r = 0)
``CYLINDER``   2      [cx, cy, r, z_min, z_max]    (vertical)
``BOX``        3      [cx, cy, cz, hx, hy, hz, cos_yaw, sin_yaw]
=============  =====  =============================================

Radii and half extents may be 0 (a point, a segment). ``obstacle_range_3d(kind, params,
p, e, half_angle, max_range, bins, out)`` and ``ground_range_3d(p, e, half_angle,
max_range, bins, out)`` (the solid half-space z <= 0) update ``out`` (float64[bins]) in
place: ``out[b] = min(out[b], d_b)`` where d_b is the distance from ``p`` to the nearest
point of the obstacle inside bin b, applied only where d_b <= max_range; ``p`` inside or
on the obstacle sets every bin to 0. Both have explicit signatures (int64 kind and bins,
float64 scalars, 1D float64 arrays of any layout), so literal arguments from a caller do not
compile new versions. Inputs are not validated here (the callers do): ``e`` unit,
0 < half_angle < pi/2, bins >= 1, len(out) == bins, finite parameters, z_min <= z_max.

Exactness (the stated bound, checked by tests/geometry/test_cone3d.py)
-------------------------------------------------------------------------
* Never a return from outside a bin: a bin is written only when a point of the obstacle
  inside the bin within range is established: a closed form, a ray hit along a direction
  inside the bin, or a GJK simplex that contains the origin / a pair of points within the
  capsule radius. Up to floating-point rounding (about 1e-9 m at these scales) and
  :data:`INTERSECT_EPS` (1e-9 m) for zero-radius cores.
* Never beyond the true range, and at most :data:`RANGE_TOL` (0.5 mm) below it: the value
  reported is the lower end of a bracket [lo, hi] of d_b with hi - lo <= 0.4 mm, lo certified
  by a GJK separation (a separating direction) or by a closed-form lower bound. Spheres and
  the ground are closed forms, exact to rounding.
* Known limit: a GJK that stalls numerically (no progress, the simplex flattened to
  rounding, again after a fresh start) counts as touching. Measured over random states, this
  happens in about 1-2% of the straddling cases and only with the obstacle within 1.2e-5 m of
  touching the bin's ball there, so a return can come from an obstacle that far outside the
  bin, and the bracket can close up to that much early (the value stays a lower bound).

Method
------
Projection onto a bin (a closed convex cone C) is closed form (the nearest of the
candidates on its faces, edges and apex). It gives everything else: the support of
K_r = C n ball(0, r) in direction w is r P_C(w) / |P_C(w)| (Moreau), the ground's range
is z / |P_C(-z_hat)|, and a sphere (c, R) is first met at range |q| - sqrt(R^2 - |c - q|^2)
with q = P_C(c) (none when |c - q| > R). Capsules, cylinders and boxes, cheapest first:
the obstacle's nearest point when it lies in the bin (exact); lower bound dist(p, obstacle)
>= out[b] (skip); the bounding sphere's range (closed form) beyond range (reject); a capsule
or a cylinder's axis capsule whose distance to K_range, a convex function along the axis,
is bounded above its radius by cutting planes (reject); a box with one separating plane
(reject). Otherwise the obstacle straddles the bin's boundary: delta(r) = dist(core, K_r) -
radius is convex and decreasing in r with its zero at d_b. GJK on core - K_r (closed-form
supports, warm-started) decides delta(r) > 0 with a separating direction (r < d_b,
certified) or delta(r) <= 0 with a common point; Newton steps from below on delta move lo,
closed-form ray casts along the GJK's nearest direction inside the bin move hi, and the
search ends with a certification just below hi. Obstacles are first clipped to the cube of
half-side max_range about p (the same points within range), so GJK works at the range's
scale whatever the obstacle's size.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .kinds import BOX, CAPSULE, CYLINDER, SPHERE
from .jit import borrowing, c_view

__all__ = [
    "SPHERE",
    "CAPSULE",
    "CYLINDER",
    "BOX",
    "PARAM_LEN",
    "RANGE_TOL",
    "INTERSECT_EPS",
    "obstacle_range_3d",
    "ground_range_3d",
    "obstacle_range_in",
    "ground_range_in",
    "WORK_LEN",
    "REGION_LEN",
    "fill_regions",
    "radar_frame",
    "bin_projection",
]

#: Length of an obstacle's parameter row.
PARAM_LEN = 8
#: Stated error bound (m): a reported range r satisfies d - RANGE_TOL <= r <= d.
RANGE_TOL = 5e-4
#: A zero-radius core within this distance (m) of the bin counts as meeting it.
INTERSECT_EPS = 1e-9
#: Iteration caps (an exhausted cap still returns a lower bound).
MAX_GJK_ITER = 64
MAX_BRACKET_ITER = 64
#: Width (m) to which the iterative path brackets a range (below RANGE_TOL: margin for rounding).
_BRACKET_TOL = 4e-4
#: GJK precision (relative gap) behind a Newton step.
_NEWTON_GAP = 0.1

_SEPARATED = 0
_INTERSECT = 1
_UNDECIDED = 2
_SIDE = 13  # per plane: flag, n (3), g+ (3), g- (3), m (3)
_MID = 11 + 2 * _SIDE
_REG_LEN = _MID + 3


# ---------------------------------------------------------------------------- frame and bins
@borrowing
def radar_frame(e):
    """(hx, hy, hz, ux, uy, uz): left h = unit(z x e) (y when e is vertical) and up u = e x h."""
    n = math.hypot(e[0], e[1])
    if n < 1e-9:
        hx, hy, hz = 0.0, 1.0, 0.0
    else:
        hx, hy, hz = -e[1] / n, e[0] / n, 0.0
    ux = e[1] * hz - e[2] * hy
    uy = e[2] * hx - e[0] * hz
    uz = e[0] * hy - e[1] * hx
    return hx, hy, hz, ux, uy, uz


@borrowing
def _fill_region(reg, e, hx, hy, hz, ux, uy, uz, half_angle, bins, b):
    """Describe bin ``b`` in ``reg``: [e, h, u, cos a, sin a, (flag, n, g+, g-, m) x 2, mid dir].

    The plane constraints are written as x . n >= 0; g+ / g- are the two edge generators
    (unit) where the plane meets the cone, m the plane's unit direction at the lateral angle psi_k
    (m and u span the plane); the outer planes of bins 0 and bins-1 are implied
    by the cone and left out.
    """
    ca = math.cos(half_angle)
    sa = math.sin(half_angle)
    reg[0] = e[0]
    reg[1] = e[1]
    reg[2] = e[2]
    reg[3] = hx
    reg[4] = hy
    reg[5] = hz
    reg[6] = ux
    reg[7] = uy
    reg[8] = uz
    reg[9] = ca
    reg[10] = sa
    width = 2.0 * half_angle / bins
    for side in range(2):
        base = 11 + _SIDE * side
        k = b + side
        active = (side == 0 and b > 0) or (side == 1 and b < bins - 1)
        if not active:
            reg[base] = 0.0
            continue
        reg[base] = 1.0
        psi = -half_angle + k * width
        c = math.cos(psi)
        s = math.sin(psi)
        sign = 1.0 if side == 0 else -1.0
        reg[base + 1] = sign * (-s * e[0] + c * hx)
        reg[base + 2] = sign * (-s * e[1] + c * hy)
        reg[base + 3] = sign * (-s * e[2] + c * hz)
        a = ca / c
        bb = math.sqrt(max(0.0, 1.0 - a * a))
        mx = c * e[0] + s * hx
        my = c * e[1] + s * hy
        mz = c * e[2] + s * hz
        reg[base + 4] = a * mx + bb * ux
        reg[base + 5] = a * my + bb * uy
        reg[base + 6] = a * mz + bb * uz
        reg[base + 7] = a * mx - bb * ux
        reg[base + 8] = a * my - bb * uy
        reg[base + 9] = a * mz - bb * uz
        reg[base + 10] = mx
        reg[base + 11] = my
        reg[base + 12] = mz
    psi = -half_angle + (b + 0.5) * width
    c = math.cos(psi)
    s = math.sin(psi)
    reg[_MID] = c * e[0] + s * hx
    reg[_MID + 1] = c * e[1] + s * hy
    reg[_MID + 2] = c * e[2] + s * hz


@borrowing
def _in_round(reg, x, y, z):
    return x * reg[0] + y * reg[1] + z * reg[2] >= reg[9] * math.sqrt(x * x + y * y + z * z)


@borrowing
def _plane_ok(reg, side, x, y, z):
    base = 11 + _SIDE * side
    if reg[base] == 0.0:
        return True
    return x * reg[base + 1] + y * reg[base + 2] + z * reg[base + 3] >= 0.0


@borrowing
def _in_region(reg, x, y, z):
    return _in_round(reg, x, y, z) and _plane_ok(reg, np.int64(0), x, y, z) and _plane_ok(reg, np.int64(1), x, y, z)


@borrowing
def _proj_round_dir(reg, x, y, z):
    """(t, gx, gy, gz) with the round cone's projection t g (t >= 0, g a unit generator) of a point
    outside the cone; t = 0 when it projects to the apex."""
    a = x * reg[0] + y * reg[1] + z * reg[2]
    px = x - a * reg[0]
    py = y - a * reg[1]
    pz = z - a * reg[2]
    b = math.sqrt(px * px + py * py + pz * pz)
    ca = reg[9]
    sa = reg[10]
    t = a * ca + b * sa
    if t <= 0.0 or b == 0.0:
        return 0.0, reg[0], reg[1], reg[2]
    gs = sa / b
    return t, ca * reg[0] + gs * px, ca * reg[1] + gs * py, ca * reg[2] + gs * pz


@borrowing
def _proj_region(reg, x, y, z):
    """Projection of (x, y, z) onto the bin (a closed convex cone): the nearest candidate among the
    point itself, the round-cone projection, the plane-face projections, the edge generators and
    the apex (the true projection lies in the relative interior of one of them).

    Every candidate is built inside the bin (to rounding) whatever the cancellation: a face
    candidate from its coordinates on the plane's basis (m, u), an edge candidate on its unit
    generator, so that even a tiny projection has a direction inside the bin.
    Returns (qx, qy, qz, dx, dy, dz): the projection and a unit direction inside the bin along it
    (the axis when the projection is the apex).
    """
    if _in_region(reg, x, y, z):
        n = math.sqrt(x * x + y * y + z * z)
        if n > 0.0:
            return x, y, z, x / n, y / n, z / n
        return 0.0, 0.0, 0.0, reg[_MID], reg[_MID + 1], reg[_MID + 2]
    bx, by, bz = 0.0, 0.0, 0.0
    dx, dy, dz = reg[_MID], reg[_MID + 1], reg[_MID + 2]
    best = x * x + y * y + z * z
    t, gx, gy, gz = _proj_round_dir(reg, x, y, z)
    if t > 0.0 and _plane_ok(reg, np.int64(0), gx, gy, gz) and _plane_ok(reg, np.int64(1), gx, gy, gz):
        qx, qy, qz = t * gx, t * gy, t * gz
        d = (x - qx) ** 2 + (y - qy) ** 2 + (z - qz) ** 2
        if d < best:
            best = d
            bx, by, bz = qx, qy, qz
            dx, dy, dz = gx, gy, gz
    for side in range(2):
        base = 11 + _SIDE * side
        if reg[base] == 0.0:
            continue
        mx, my, mz = reg[base + 10], reg[base + 11], reg[base + 12]
        cm = x * mx + y * my + z * mz
        cu = x * reg[6] + y * reg[7] + z * reg[8]
        qx, qy, qz = cm * mx + cu * reg[6], cm * my + cu * reg[7], cm * mz + cu * reg[8]
        if cm > 0.0 and _in_round(reg, qx, qy, qz) and _plane_ok(reg, 1 - side, qx, qy, qz):
            d = (x - qx) ** 2 + (y - qy) ** 2 + (z - qz) ** 2
            if d < best:
                best = d
                bx, by, bz = qx, qy, qz
                n = math.sqrt(qx * qx + qy * qy + qz * qz)
                dx, dy, dz = qx / n, qy / n, qz / n
        for g in range(2):
            o = base + 4 + 3 * g
            gx, gy, gz = reg[o], reg[o + 1], reg[o + 2]
            t = x * gx + y * gy + z * gz
            if t > 0.0:
                qx, qy, qz = t * gx, t * gy, t * gz
                d = (x - qx) ** 2 + (y - qy) ** 2 + (z - qz) ** 2
                if d < best:
                    best = d
                    bx, by, bz = qx, qy, qz
                    dx, dy, dz = gx, gy, gz
    return bx, by, bz, dx, dy, dz


@njit(cache=True)
def bin_projection(p, e, half_angle, bins, b, x):
    """Nearest point (relative to ``p``) of bin ``b`` to the relative point ``x`` (float64[3])."""
    reg = np.empty(_REG_LEN)
    hx, hy, hz, ux, uy, uz = radar_frame(e)
    _fill_region(reg, e, hx, hy, hz, ux, uy, uz, half_angle, bins, b)
    qx, qy, qz, _, _, _ = _proj_region(reg, x[0], x[1], x[2])
    return np.array([qx, qy, qz])


@borrowing
def _support_k1(reg, wx, wy, wz):
    """Support point of K_1 = bin n unit ball in direction w: P_C(w) / |P_C(w)|, or the apex."""
    qx, qy, qz, dx, dy, dz = _proj_region(reg, wx, wy, wz)
    if qx == 0.0 and qy == 0.0 and qz == 0.0:
        return 0.0, 0.0, 0.0
    return dx, dy, dz


@borrowing
def _sphere_bin(reg, cx, cy, cz, r):
    """Range of the nearest point of the ball (c, r) (c relative to the apex, |c| > r) in the bin; inf if none."""
    qx, qy, qz, _, _, _ = _proj_region(reg, cx, cy, cz)
    d2 = (cx - qx) ** 2 + (cy - qy) ** 2 + (cz - qz) ** 2
    if d2 > r * r:
        return np.inf
    rho = math.sqrt(qx * qx + qy * qy + qz * qz)
    return max(rho - math.sqrt(r * r - d2), 0.0)


@borrowing
def _dist_k(reg, cap, x, y, z, dx, dy, dz):
    """(f, f'): distance from (x, y, z) to K_cap = bin n ball(cap) and its derivative along d."""
    qx, qy, qz, _, _, _ = _proj_region(reg, x, y, z)
    n = math.sqrt(qx * qx + qy * qy + qz * qz)
    if n > cap:
        f = cap / n
        qx, qy, qz = f * qx, f * qy, f * qz
    vx, vy, vz = x - qx, y - qy, z - qz
    f = math.sqrt(vx * vx + vy * vy + vz * vz)
    if f <= 0.0:
        return 0.0, 0.0
    return f, (vx * dx + vy * dy + vz * dz) / f


@borrowing
def _segment_lower_bound(reg, cap, ax, ay, az, dx, dy, dz, radius):
    """Certified lower bound of min over t in [0, 1] of dist(a + t d, K_cap), a convex function of t
    (Kelley's cutting planes with the closed-form gradient, at most 6 evaluations); it stops as soon
    as the bound exceeds ``radius`` (the segment's capsule then misses the bin within cap) or a
    point within ``radius`` is found (then it returns that distance, <= radius)."""
    f0, g0 = _dist_k(reg, cap, ax, ay, az, dx, dy, dz)
    if f0 <= radius or g0 >= 0.0:
        return f0
    f1, g1 = _dist_k(reg, cap, ax + dx, ay + dy, az + dz, dx, dy, dz)
    if f1 <= radius or g1 <= 0.0:
        return f1
    t0, t1 = 0.0, 1.0
    lb = 0.0
    for _ in range(4):
        den = g0 - g1
        if not den < 0.0:
            return min(f0, f1)
        tc = (f1 - g1 * t1 - f0 + g0 * t0) / den
        tc = min(max(tc, t0), t1)
        lb = f0 + g0 * (tc - t0)
        if lb > radius:
            return lb
        f, g = _dist_k(reg, cap, ax + tc * dx, ay + tc * dy, az + tc * dz, dx, dy, dz)
        if f <= radius:
            return f
        if g >= 0.0:
            t1, f1, g1 = tc, f, g
        else:
            t0, f0, g0 = tc, f, g
    return max(lb, 0.0)


@borrowing
def _box_separated(reg, cap, q, p, cx, cy, cz):
    """True when the plane normal to w = c - P_K(c) (c the box centre, K = bin n ball(cap))
    separates the box from K: min over the box of w.x > max over K of w.x (a certificate)."""
    qx, qy, qz, _, _, _ = _proj_region(reg, cx, cy, cz)
    n = math.sqrt(qx * qx + qy * qy + qz * qz)
    if n > cap:
        f = cap / n
        qx, qy, qz = f * qx, f * qy, f * qz
    wx, wy, wz = cx - qx, cy - qy, cz - qz
    if wx == 0.0 and wy == 0.0 and wz == 0.0:
        return False
    c, s = q[6], q[7]
    low = wx * cx + wy * cy + wz * cz
    low -= q[3] * abs(c * wx + s * wy) + q[4] * abs(-s * wx + c * wy) + q[5] * abs(wz)
    px, py, pz, _, _, _ = _proj_region(reg, wx, wy, wz)
    high = cap * math.sqrt(px * px + py * py + pz * pz)
    return low > high


# ---------------------------------------------------------------------------- obstacles
@borrowing
def _nearest(kind, q, p):
    """(dx, dy, dz, dist): the obstacle's nearest point relative to p, and its distance (0 inside)."""
    if kind == SPHERE or kind == CAPSULE:
        if kind == SPHERE:
            sx, sy, sz, r = q[0], q[1], q[2], q[3]
        else:
            ax, ay, az = q[0], q[1], q[2]
            abx, aby, abz = q[3] - ax, q[4] - ay, q[5] - az
            den = abx * abx + aby * aby + abz * abz
            t = 0.0
            if den > 0.0:
                t = ((p[0] - ax) * abx + (p[1] - ay) * aby + (p[2] - az) * abz) / den
                t = min(max(t, 0.0), 1.0)
            sx, sy, sz, r = ax + t * abx, ay + t * aby, az + t * abz, q[6]
        dx, dy, dz = sx - p[0], sy - p[1], sz - p[2]
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
        if n <= r:
            return 0.0, 0.0, 0.0, 0.0
        f = 1.0 - r / n
        return f * dx, f * dy, f * dz, n - r
    if kind == CYLINDER:
        cx, cy, r, z0, z1 = q[0], q[1], q[2], q[3], q[4]
        vx, vy = p[0] - cx, p[1] - cy
        n = math.hypot(vx, vy)
        if n > r:
            f = r / n
            nx, ny = cx + f * vx, cy + f * vy
        else:
            nx, ny = p[0], p[1]
        nz = min(max(p[2], z0), z1)
        dx, dy, dz = nx - p[0], ny - p[1], nz - p[2]
        return dx, dy, dz, math.sqrt(dx * dx + dy * dy + dz * dz)
    # BOX
    c, s = q[6], q[7]
    vx, vy, vz = p[0] - q[0], p[1] - q[1], p[2] - q[2]
    lx = c * vx + s * vy
    ly = -s * vx + c * vy
    cx = min(max(lx, -q[3]), q[3]) - lx
    cy = min(max(ly, -q[4]), q[4]) - ly
    cz = min(max(vz, -q[5]), q[5]) - vz
    dx = c * cx - s * cy
    dy = s * cx + c * cy
    return dx, dy, cz, math.sqrt(cx * cx + cy * cy + cz * cz)


@borrowing
def _bounding(kind, q, p):
    """(cx, cy, cz, radius): a ball containing the obstacle, centre relative to p and inside the core."""
    if kind == SPHERE:
        return q[0] - p[0], q[1] - p[1], q[2] - p[2], q[3]
    if kind == CAPSULE:
        abx, aby, abz = q[3] - q[0], q[4] - q[1], q[5] - q[2]
        half = 0.5 * math.sqrt(abx * abx + aby * aby + abz * abz)
        return 0.5 * (q[0] + q[3]) - p[0], 0.5 * (q[1] + q[4]) - p[1], 0.5 * (q[2] + q[5]) - p[2], half + q[6]
    if kind == CYLINDER:
        hz = 0.5 * (q[4] - q[3])
        return q[0] - p[0], q[1] - p[1], 0.5 * (q[3] + q[4]) - p[2], math.sqrt(q[2] * q[2] + hz * hz)
    return q[0] - p[0], q[1] - p[1], q[2] - p[2], math.sqrt(q[3] * q[3] + q[4] * q[4] + q[5] * q[5])


@borrowing
def _core_support(kind, q, p, wx, wy, wz):
    """Support point (relative to p) of the obstacle's core in direction w (capsule: its segment)."""
    if kind == CAPSULE:
        if wx * (q[3] - q[0]) + wy * (q[4] - q[1]) + wz * (q[5] - q[2]) > 0.0:
            return q[3] - p[0], q[4] - p[1], q[5] - p[2]
        return q[0] - p[0], q[1] - p[1], q[2] - p[2]
    if kind == CYLINDER:
        n = math.hypot(wx, wy)
        sx, sy = q[0], q[1]
        if n > 0.0:
            sx += q[2] * wx / n
            sy += q[2] * wy / n
        sz = q[4] if wz > 0.0 else q[3]
        return sx - p[0], sy - p[1], sz - p[2]
    if kind == BOX:
        c, s = q[6], q[7]
        a1 = c * wx + s * wy
        a2 = -s * wx + c * wy
        hx = q[3] if a1 > 0.0 else -q[3]
        hy = q[4] if a2 > 0.0 else -q[4]
        hz = q[5] if wz > 0.0 else -q[5]
        return q[0] + c * hx - s * hy - p[0], q[1] + s * hx + c * hy - p[1], q[2] + hz - p[2]
    return q[0] - p[0], q[1] - p[1], q[2] - p[2]


@borrowing
def _clip(kind, q, p, m, out):
    """Parameters (into ``out``) of the part of the obstacle within the cube |x - p|_inf <= m (box
    frame for boxes), or the ball's chord for a capsule's segment: the same nearest points within
    range m, with coordinates of the size of the range (GJK precision does not degrade with the
    obstacle's size). Needs the obstacle to come within m of p."""
    for i in range(PARAM_LEN):
        out[i] = q[i]
    if kind == BOX:
        c, s = q[6], q[7]
        vx, vy, vz = p[0] - q[0], p[1] - q[1], p[2] - q[2]
        loc0 = c * vx + s * vy
        loc1 = -s * vx + c * vy
        lo0, hi0 = max(-q[3], loc0 - m), min(q[3], loc0 + m)
        lo1, hi1 = max(-q[4], loc1 - m), min(q[4], loc1 + m)
        lo2, hi2 = max(-q[5], vz - m), min(q[5], vz + m)
        m0, m1, m2 = 0.5 * (lo0 + hi0), 0.5 * (lo1 + hi1), 0.5 * (lo2 + hi2)
        out[0] = q[0] + c * m0 - s * m1
        out[1] = q[1] + s * m0 + c * m1
        out[2] = q[2] + m2
        out[3] = max(0.5 * (hi0 - lo0), 0.0)
        out[4] = max(0.5 * (hi1 - lo1), 0.0)
        out[5] = max(0.5 * (hi2 - lo2), 0.0)
    elif kind == CYLINDER:
        out[3] = max(q[3], p[2] - m)
        out[4] = max(min(q[4], p[2] + m), out[3])
    elif kind == CAPSULE:
        dx, dy, dz = q[3] - q[0], q[4] - q[1], q[5] - q[2]
        ox, oy, oz = q[0] - p[0], q[1] - p[1], q[2] - p[2]
        A = dx * dx + dy * dy + dz * dz
        if A > 0.0:
            rr = m + q[6]
            B = ox * dx + oy * dy + oz * dz
            Cc = ox * ox + oy * oy + oz * oz - rr * rr
            disc = B * B - A * Cc
            if disc > 0.0:
                sq = math.sqrt(disc)
                t0 = max((-B - sq) / A, 0.0)
                t1 = min((-B + sq) / A, 1.0)
                if t0 <= t1:
                    out[0], out[1], out[2] = q[0] + t0 * dx, q[1] + t0 * dy, q[2] + t0 * dz
                    out[3], out[4], out[5] = q[0] + t1 * dx, q[1] + t1 * dy, q[2] + t1 * dz


# ---------------------------------------------------------------------------- GJK
@borrowing
def _seg_t(S, i, j):
    """Parameter in [0, 1] of the point of W_i + t (W_j - W_i) nearest the origin."""
    dx = S[j, 0] - S[i, 0]
    dy = S[j, 1] - S[i, 1]
    dz = S[j, 2] - S[i, 2]
    den = dx * dx + dy * dy + dz * dz
    if den <= 0.0:
        return 0.0
    t = -(S[i, 0] * dx + S[i, 1] * dy + S[i, 2] * dz) / den
    return min(max(t, 0.0), 1.0)


@borrowing
def _tri(S, i, j, k):
    """Barycentric weights (on W_i, W_j, W_k) of the triangle's point nearest the origin (Voronoi regions)."""
    ax, ay, az = S[i, 0], S[i, 1], S[i, 2]
    abx, aby, abz = S[j, 0] - ax, S[j, 1] - ay, S[j, 2] - az
    acx, acy, acz = S[k, 0] - ax, S[k, 1] - ay, S[k, 2] - az
    d1 = -(abx * ax + aby * ay + abz * az)
    d2 = -(acx * ax + acy * ay + acz * az)
    if d1 <= 0.0 and d2 <= 0.0:
        return 1.0, 0.0, 0.0
    d3 = -(abx * S[j, 0] + aby * S[j, 1] + abz * S[j, 2])
    d4 = -(acx * S[j, 0] + acy * S[j, 1] + acz * S[j, 2])
    if d3 >= 0.0 and d4 <= d3:
        return 0.0, 1.0, 0.0
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return 1.0 - v, v, 0.0
    d5 = -(abx * S[k, 0] + aby * S[k, 1] + abz * S[k, 2])
    d6 = -(acx * S[k, 0] + acy * S[k, 1] + acz * S[k, 2])
    if d6 >= 0.0 and d5 <= d6:
        return 0.0, 0.0, 1.0
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return 1.0 - w, 0.0, w
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return 0.0, 1.0 - w, w
    den = va + vb + vc
    if den <= 0.0:  # degenerate (collinear) triangle: the best of its edges
        best = np.inf
        li, lj, lk = 1.0, 0.0, 0.0
        for m in range(3):
            if m == 0:
                t = _seg_t(S, i, j)
                wi, wj, wk = 1.0 - t, t, 0.0
            elif m == 1:
                t = _seg_t(S, i, k)
                wi, wj, wk = 1.0 - t, 0.0, t
            else:
                t = _seg_t(S, j, k)
                wi, wj, wk = 0.0, 1.0 - t, t
            px = wi * S[i, 0] + wj * S[j, 0] + wk * S[k, 0]
            py = wi * S[i, 1] + wj * S[j, 1] + wk * S[k, 1]
            pz = wi * S[i, 2] + wj * S[j, 2] + wk * S[k, 2]
            dd = px * px + py * py + pz * pz
            if dd < best:
                best = dd
                li, lj, lk = wi, wj, wk
        return li, lj, lk
    v = vb / den
    w = vc / den
    return 1.0 - v - w, v, w


@borrowing
def _closest(S, L, n):
    """Nearest point of the simplex W_0..W_{n-1} (rows 0-3 of S) to the origin: weights into L.

    Returns True when the origin lies inside a tetrahedron (then L is unused)."""
    L[0] = L[1] = L[2] = L[3] = 0.0
    if n == 1:
        L[0] = 1.0
        return False
    if n == 2:
        t = _seg_t(S, np.int64(0), np.int64(1))
        L[0] = 1.0 - t
        L[1] = t
        return False
    if n == 3:
        L[0], L[1], L[2] = _tri(S, np.int64(0), np.int64(1), np.int64(2))
        return False
    # outside: the nearest point is on a face whose plane does not have the origin clearly on its
    # inner side (the minimum over those, robust to flat simplices; no progress ends GJK); inside
    # only when the origin is on the inner side of every face by a margin
    scale = 0.0
    for i in range(4):
        scale = max(scale, abs(S[i, 0]), abs(S[i, 1]), abs(S[i, 2]))
    margin = 1e-12 * (1.0 + scale)
    best = np.inf
    inside = True
    for f in range(4):
        if f == 0:
            i, j, k, o = 0, 1, 2, 3
        elif f == 1:
            i, j, k, o = 0, 1, 3, 2
        elif f == 2:
            i, j, k, o = 0, 2, 3, 1
        else:
            i, j, k, o = 1, 2, 3, 0
        abx, aby, abz = S[j, 0] - S[i, 0], S[j, 1] - S[i, 1], S[j, 2] - S[i, 2]
        acx, acy, acz = S[k, 0] - S[i, 0], S[k, 1] - S[i, 1], S[k, 2] - S[i, 2]
        nx = aby * acz - abz * acy
        ny = abz * acx - abx * acz
        nz = abx * acy - aby * acx
        sp = -(S[i, 0] * nx + S[i, 1] * ny + S[i, 2] * nz)
        sd = (S[o, 0] - S[i, 0]) * nx + (S[o, 1] - S[i, 1]) * ny + (S[o, 2] - S[i, 2]) * nz
        mn = margin * math.sqrt(nx * nx + ny * ny + nz * nz)
        if not (sp * sd > 0.0 and abs(sp) > mn and abs(sd) > mn):  # (a flat simplex is never clear)
            inside = False
        else:
            continue  # the origin is clearly on this face's inner side: not its nearest face
        wi, wj, wk = _tri(S, i, j, k)
        px = wi * S[i, 0] + wj * S[j, 0] + wk * S[k, 0]
        py = wi * S[i, 1] + wj * S[j, 1] + wk * S[k, 1]
        pz = wi * S[i, 2] + wj * S[j, 2] + wk * S[k, 2]
        dd = px * px + py * py + pz * pz
        if dd < best:
            best = dd
            L[0] = L[1] = L[2] = L[3] = 0.0
            L[i] = wi
            L[j] = wj
            L[k] = wk
    return inside


@borrowing
def _compact(S, L, n):
    """Drop the simplex vertices with zero weight (rows W 0-3, A 4-7, K 8-11 of S); the new count."""
    m = 0
    for i in range(n):
        if L[i] > 0.0:
            if m != i:
                for c in range(3):
                    S[m, c] = S[i, c]
                    S[4 + m, c] = S[4 + i, c]
                    S[8 + m, c] = S[8 + i, c]
                L[m] = L[i]
            m += 1
    return m


@borrowing
def _gjk(kind, q, p, reg, r, R, S, L, n, rel_gap):
    """Decide whether dist(core, K_r) <= R. Returns (status, n, lb, slope).

    status: _SEPARATED (certified: lb > R is a lower bound of the distance, so the obstacle
    misses K_r), _INTERSECT (a point of K_r within R (INTERSECT_EPS when R = 0) of the core),
    _UNDECIDED (iteration cap or numerical stall; the distance is within rounding of R).
    slope: minus the derivative of the distance in r at the current nearest pair (Newton).
    A separation is returned once the gap between the distance's bounds is below ``rel_gap``
    times lb - R (0: as soon as it is certified, without a slope).
    The simplex (n rows of S: W = A - r K, A on the core, K in K_1) is kept for a warm start;
    on separation row 12 holds the current nearest point of K_1 (a direction inside the bin).
    """
    for i in range(n):
        for c in range(3):
            S[i, c] = S[4 + i, c] - r * S[8 + i, c]
    if n == 0:
        ax, ay, az, _ = _bounding(kind, q, p)
        S[4, 0], S[4, 1], S[4, 2] = ax, ay, az
        S[8, 0], S[8, 1], S[8, 2] = 0.5 * reg[_MID], 0.5 * reg[_MID + 1], 0.5 * reg[_MID + 2]
        for c in range(3):
            S[0, c] = S[4, c] - r * S[8, c]
        n = 1
    lb = -np.inf
    eps = R if R > 0.0 else INTERSECT_EPS
    prev = np.inf
    for _ in range(MAX_GJK_ITER):
        if _closest(S, L, n):
            return _INTERSECT, n, lb, 0.0
        n = _compact(S, L, n)
        vx = vy = vz = 0.0
        for i in range(n):
            vx += L[i] * S[i, 0]
            vy += L[i] * S[i, 1]
            vz += L[i] * S[i, 2]
        vv = math.sqrt(vx * vx + vy * vy + vz * vz)
        if vv <= eps:
            return _INTERSECT, n, lb, 0.0
        ax, ay, az = _core_support(kind, q, p, -vx, -vy, -vz)
        kx, ky, kz = _support_k1(reg, vx, vy, vz)
        wx, wy, wz = ax - r * kx, ay - r * ky, az - r * kz
        low = (vx * wx + vy * wy + vz * wz) / vv
        if low > lb:
            lb = low
        gap = vv - lb
        stalled = vv >= prev * (1.0 - 1e-12)
        prev = vv
        if lb > R and (gap <= rel_gap * (lb - R) or gap <= 1e-10 * (1.0 + vv) or stalled):
            sx = sy = sz = 0.0
            for i in range(n):
                sx += L[i] * S[8 + i, 0]
                sy += L[i] * S[8 + i, 1]
                sz += L[i] * S[8 + i, 2]
            slope = (vx * sx + vy * sy + vz * sz) / vv
            S[12, 0], S[12, 1], S[12, 2] = sx, sy, sz
            return _SEPARATED, n, lb, slope
        if gap <= 1e-10 * (1.0 + vv) or stalled:
            return _UNDECIDED, n, lb, 0.0
        S[n, 0], S[n, 1], S[n, 2] = wx, wy, wz
        S[4 + n, 0], S[4 + n, 1], S[4 + n, 2] = ax, ay, az
        S[8 + n, 0], S[8 + n, 1], S[8 + n, 2] = kx, ky, kz
        n += 1
    return _UNDECIDED, n, lb, 0.0


@borrowing
def _ray_sphere(cx, cy, cz, r, ux, uy, uz):
    b = ux * cx + uy * cy + uz * cz
    disc = b * b - (cx * cx + cy * cy + cz * cz - r * r)
    if disc < 0.0:
        return np.inf
    t = b - math.sqrt(disc)
    return t if t >= 0.0 else np.inf


@borrowing
def _ray_hit(kind, q, p, ux, uy, uz):
    """First range along the unit ray p + t u that meets the obstacle (capsule, cylinder, box;
    p outside it), inf if none (a zero-radius capsule is never hit)."""
    if kind == CAPSULE:
        r = q[6]
        if r <= 0.0:
            return np.inf
        ax, ay, az = q[0] - p[0], q[1] - p[1], q[2] - p[2]
        bx, by, bz = q[3] - p[0], q[4] - p[1], q[5] - p[2]
        t = min(_ray_sphere(ax, ay, az, r, ux, uy, uz), _ray_sphere(bx, by, bz, r, ux, uy, uz))
        dx, dy, dz = bx - ax, by - ay, bz - az
        dd = dx * dx + dy * dy + dz * dz
        if dd > 0.0:
            md = -(ax * dx + ay * dy + az * dz)
            nd = ux * dx + uy * dy + uz * dz
            mn = -(ax * ux + ay * uy + az * uz)
            a = dd - nd * nd
            c = dd * (ax * ax + ay * ay + az * az - r * r) - md * md
            b = dd * mn - nd * md
            if a > 1e-14 * dd and c > 0.0:
                disc = b * b - a * c
                if disc >= 0.0:
                    tb = (-b - math.sqrt(disc)) / a
                    s = md + tb * nd
                    if tb >= 0.0 and 0.0 <= s <= dd and tb < t:
                        t = tb
        return t
    if kind == CYLINDER:
        ox, oy = p[0] - q[0], p[1] - q[1]
        r = q[2]
        a = ux * ux + uy * uy
        c = ox * ox + oy * oy - r * r
        if a <= 0.0:
            if c > 0.0:
                return np.inf
            t0, t1 = -np.inf, np.inf
        else:
            b = ox * ux + oy * uy
            disc = b * b - a * c
            if disc < 0.0:
                return np.inf
            sq = math.sqrt(disc)
            t0, t1 = (-b - sq) / a, (-b + sq) / a
        z0, z1 = q[3] - p[2], q[4] - p[2]
        if uz == 0.0:
            if z0 > 0.0 or z1 < 0.0:
                return np.inf
        else:
            za, zb = z0 / uz, z1 / uz
            t0 = max(t0, min(za, zb))
            t1 = min(t1, max(za, zb))
        t0 = max(t0, 0.0)
        return t0 if t0 <= t1 else np.inf
    # BOX: slabs in the box frame
    c, s = q[6], q[7]
    vx, vy, vz = p[0] - q[0], p[1] - q[1], p[2] - q[2]
    o0, o1, o2 = c * vx + s * vy, -s * vx + c * vy, vz
    d0, d1, d2 = c * ux + s * uy, -s * ux + c * uy, uz
    t0, t1 = 0.0, np.inf
    for i in range(3):
        if i == 0:
            o, d, h = o0, d0, q[3]
        elif i == 1:
            o, d, h = o1, d1, q[4]
        else:
            o, d, h = o2, d2, q[5]
        if d == 0.0:
            if o < -h or o > h:
                return np.inf
        else:
            ta, tb = (-h - o) / d, (h - o) / d
            t0 = max(t0, min(ta, tb))
            t1 = min(t1, max(ta, tb))
    return t0 if t0 <= t1 else np.inf


@borrowing
def _generic_range(kind, q, p, reg, lo, cap, R, S, L, qc):
    """Certified lower bound (within RANGE_TOL) of the bin range of a capsule / cylinder / box, given a
    lower bound ``lo``; -1 when the obstacle misses the bin within ``cap``.

    lo only grows on a GJK separation at lo (certified); hi only falls to a ray hit along a
    direction inside the bin or to a GJK intersection at hi (both certified points of the
    obstacle in the bin). Newton steps from below on the convex delta(r) move lo. ``S`` (13, 3),
    ``L`` (4,) and ``qc`` (PARAM_LEN,): work space (the simplex, its weights, the clipped obstacle).
    """
    _clip(kind, q, p, 1.0001 * cap + 1e-9, qc)
    q = qc
    st, n, lb, slope = _gjk(kind, q, p, reg, lo, R, S, L, np.int64(0), _NEWTON_GAP)
    if st != _SEPARATED:
        return lo
    hi = np.inf
    step = (lb - R) / slope if slope > 1e-12 else -1.0  # Newton step from lo (kept until lo moves)
    for _ in range(MAX_BRACKET_ITER):
        if st == _SEPARATED:
            kx, ky, kz = S[12, 0], S[12, 1], S[12, 2]
            kn = math.sqrt(kx * kx + ky * ky + kz * kz)
            if kn > 0.0:
                t = _ray_hit(kind, q, p, kx / kn, ky / kn, kz / kn)
                if t < hi:
                    hi = t
        if hi <= cap and hi - lo <= _BRACKET_TOL:
            break  # (a hit beyond the cap proves nothing within range: the cap is tested below)
        if hi <= cap:
            # a point is known at hi: Newton from lo, certify just below hi once it gets there
            cand = lo + step if step > 0.0 else 0.5 * (lo + hi)
            if cand >= hi:  # the model overshoots (its slope is approximate): bisect
                cand = 0.5 * (lo + hi)
            elif cand >= hi - _BRACKET_TOL:
                cand = hi - 0.9 * _BRACKET_TOL
        elif step > 0.0:
            cand = lo + max(step, 0.9 * _BRACKET_TOL)  # converged without a ray hit: confirm
            if cand >= cap:
                cand = cap
        else:
            cand = cap  # not approaching: test the cap
        # a test that ends the search on a separation needs no Newton precision
        final = cand >= cap or cand >= hi - _BRACKET_TOL
        gap = 1e300 if final else _NEWTON_GAP
        st, n, lb, slope = _gjk(kind, q, p, reg, cand, R, S, L, n, gap)
        if st == _UNDECIDED:  # a warm simplex can be too flat: start afresh
            st, n, lb, slope = _gjk(kind, q, p, reg, cand, R, S, L, np.int64(0), gap)
        if st == _SEPARATED:
            if cand >= cap:
                return -1.0
            lo = cand
            step = (lb - R) / slope if slope > 1e-12 else -1.0
        else:
            hi = cand
    return lo if lo <= cap else -1.0


# ---------------------------------------------------------------------------- public kernels
#: Explicit signatures: one compiled version whatever the callers pass (a literal kind code or
#: bin count would otherwise compile a specialisation of its own); arrays of any layout.
_SIG_OBSTACLE = "void(int64, float64[:], float64[:], float64[:], float64, float64, int64, float64[:])"
_SIG_GROUND = "void(float64[:], float64[:], float64, float64, int64, float64[:])"
_SIG_OBSTACLE_IN = "void(int64, float64[:], float64[:], float64, int64, float64[:], float64[::1], float64[::1])"
_SIG_GROUND_IN = "void(float64[:], float64, int64, float64[:], float64[::1])"

#: Length of one bin's region in the ``regions`` array of :func:`fill_regions` (bins x REGION_LEN).
REGION_LEN = _REG_LEN
#: Length of the float64 work space of :func:`obstacle_range_in`: a GJK simplex (13 x 3), its
#: weights (4) and a clipped obstacle row.
WORK_LEN = 13 * 3 + 4 + PARAM_LEN


@borrowing
def fill_regions(e, half_angle, bins, regions):
    """Describe every bin of the cone about the unit axis ``e`` in ``regions`` (bins *
    :data:`REGION_LEN`, C-contiguous), once per scan for all the obstacles it folds in."""
    hx, hy, hz, ux, uy, uz = radar_frame(e)
    for b in range(bins):
        _fill_region(regions[b * _REG_LEN : (b + 1) * _REG_LEN], e, hx, hy, hz, ux, uy, uz, half_angle, bins, b)


@borrowing(inline=True)
def _work_parts(work):
    """The simplex, weights and clipped-row views of a :data:`WORK_LEN` work array."""
    return c_view(work[:39], (13, 3)), work[39:43], work[43 : 43 + PARAM_LEN]


@borrowing(signature=_SIG_OBSTACLE_IN)
def obstacle_range_in(kind, params, p, max_range, bins, out, regions, work):
    """:func:`obstacle_range_3d` with the bins' ``regions`` filled by :func:`fill_regions` (they
    carry the axis and the half angle) and the caller's :data:`WORK_LEN` float64 ``work`` space."""
    dx, dy, dz, d0 = _nearest(kind, params, p)
    if d0 <= 0.0:
        for b in range(bins):
            out[b] = 0.0
        return
    if d0 > max_range:
        return
    bcx, bcy, bcz, brad = _bounding(kind, params, p)
    S, L, qc = _work_parts(work)
    radius = params[6] if kind == CAPSULE else 0.0
    for b in range(bins):
        cap = min(out[b], max_range)
        if d0 >= out[b]:
            continue
        reg = regions[b * _REG_LEN : (b + 1) * _REG_LEN]
        if _in_region(reg, dx, dy, dz):
            out[b] = min(out[b], d0)
            continue
        if kind == SPHERE:
            d = _sphere_bin(reg, bcx, bcy, bcz, brad)
            if d <= max_range and d < out[b]:
                out[b] = d
            continue
        dbs = _sphere_bin(reg, bcx, bcy, bcz, brad)
        if not dbs <= cap:
            continue
        if kind == CAPSULE or kind == CYLINDER:
            # exact rejection by the obstacle's capsule (a cylinder's: its axis, radius r)
            if kind == CAPSULE:
                ax, ay, az = params[0] - p[0], params[1] - p[1], params[2] - p[2]
                sx, sy, sz = params[3] - params[0], params[4] - params[1], params[5] - params[2]
            else:
                ax, ay, az = params[0] - p[0], params[1] - p[1], params[3] - p[2]
                sx, sy, sz = 0.0, 0.0, params[4] - params[3]
            if _segment_lower_bound(reg, cap, ax, ay, az, sx, sy, sz, params[6] if kind == CAPSULE else params[2]) > (
                params[6] if kind == CAPSULE else params[2]
            ):
                continue
        elif kind == BOX and _box_separated(reg, cap, params, p, bcx, bcy, bcz):
            continue
        d = _generic_range(kind, params, p, reg, max(d0, dbs), cap, radius, S, L, qc)
        if d >= 0.0 and d < out[b]:
            out[b] = d


@borrowing(signature=_SIG_GROUND_IN)
def ground_range_in(p, max_range, bins, out, regions):
    """:func:`ground_range_3d` with the bins' ``regions`` filled by :func:`fill_regions`."""
    z = p[2]
    if z <= 0.0:
        for b in range(bins):
            out[b] = 0.0
        return
    if z > max_range:
        return
    for b in range(bins):
        qx, qy, qz, _, _, _ = _proj_region(regions[b * _REG_LEN : (b + 1) * _REG_LEN], 0.0, 0.0, -1.0)
        m = math.sqrt(qx * qx + qy * qy + qz * qz)
        if m > 0.0:
            d = z / m
            if d <= max_range and d < out[b]:
                out[b] = d


@njit(_SIG_OBSTACLE, cache=True)
def obstacle_range_3d(kind, params, p, e, half_angle, max_range, bins, out):
    """Fold one obstacle into the per-bin ranges ``out`` (module doc: contract and bound)."""
    regions = np.empty(bins * _REG_LEN)
    fill_regions(e, half_angle, bins, regions)
    obstacle_range_in(kind, params, p, max_range, bins, out, regions, np.empty(WORK_LEN))


@njit(_SIG_GROUND, cache=True)
def ground_range_3d(p, e, half_angle, max_range, bins, out):
    """Fold the solid ground z <= 0 into ``out``: range z / max over the bin's unit directions of -v_z."""
    regions = np.empty(bins * _REG_LEN)
    fill_regions(e, half_angle, bins, regions)
    ground_range_in(p, max_range, bins, out, regions)
