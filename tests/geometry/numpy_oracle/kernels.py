"""Vectorised per-primitive kernels: projection (nearest point), signed distance, ray hits.

Every function takes flat arrays with one row per (query, obstacle) pair, so that
the same code serves one environment or thousands. Units are metres, frame is
the world frame. A "projection" is the nearest point of the (closed, convex)
obstacle to the query point; inside an obstacle it is the point itself.

Signed distance (``sdf``) is negative inside. All primitives here are convex, so
their signed distance is a convex function of the query point: the swept
collision test relies on that.
"""

from __future__ import annotations

import numpy as np

NO_HIT = np.inf


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("...i,...i->...", v, v))


def segment_projection(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Nearest point to ``p`` on segment ``a``-``b`` (any dimension), shapes (K, d)."""
    ab = b - a
    denom = np.einsum("ij,ij->i", ab, ab)
    t = np.einsum("ij,ij->i", p - a, ab) / np.where(denom > 0.0, denom, 1.0)
    t = np.clip(t, 0.0, 1.0)
    return a + t[:, None] * ab


# ---------------------------------------------------------------- capsules
def capsule_sdf(p: np.ndarray, a: np.ndarray, b: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Signed distance to a capsule (segment a-b of radius r; a circle or sphere when a == b)."""
    return _norm(p - segment_projection(p, a, b)) - r


def capsule_projection(p: np.ndarray, a: np.ndarray, b: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Nearest point of a capsule to ``p`` (``p`` itself when inside)."""
    q = segment_projection(p, a, b)
    d = p - q
    n = _norm(d)
    scale = np.where(n > r, r / np.where(n > 0, n, 1.0), 1.0)
    return q + d * scale[:, None]


def ray_sphere_hit(o: np.ndarray, u: np.ndarray, c: np.ndarray, r: np.ndarray) -> np.ndarray:
    """First t >= 0 with |o + t u - c| <= r for unit ``u``; 0 when ``o`` is inside; inf if none."""
    oc = o - c
    b = np.einsum("ij,ij->i", oc, u)
    cc = np.einsum("ij,ij->i", oc, oc) - r * r
    disc = b * b - cc
    sq = np.sqrt(np.maximum(disc, 0.0))
    t0 = -b - sq
    t1 = -b + sq
    t = np.where(cc <= 0.0, 0.0, np.where((disc >= 0.0) & (t1 >= 0.0), np.maximum(t0, 0.0), NO_HIT))
    return t


def ray_capsule_hit_2d(o: np.ndarray, u: np.ndarray, a: np.ndarray, b: np.ndarray, r: np.ndarray) -> np.ndarray:
    """First hit of the 2D ray o + t u (unit u) with a capsule; exact, 0 inside, inf if none."""
    n = len(o)
    ends = ray_sphere_hit(
        np.concatenate([o, o]), np.concatenate([u, u]), np.concatenate([a, b]), np.concatenate([r, r])
    )
    t = np.minimum(ends[:n], ends[n:])
    ab = b - a
    length = np.hypot(ab[:, 0], ab[:, 1])
    has_body = length > 0.0
    inv = 1.0 / np.where(has_body, length, 1.0)
    ax, ay = ab[:, 0] * inv, ab[:, 1] * inv
    d0, d1 = o[:, 0] - a[:, 0], o[:, 1] - a[:, 1]
    # the body in the capsule frame (x along a->b, y to its left) is [0, L] x [-r, r]: two slabs
    ox, oy = d0 * ax + d1 * ay, d1 * ax - d0 * ay
    ux, uy = u[:, 0] * ax + u[:, 1] * ay, u[:, 1] * ax - u[:, 0] * ay
    with np.errstate(divide="ignore", invalid="ignore"):
        x0, x1 = -ox / ux, (length - ox) / ux
        y0, y1 = (-r - oy) / uy, (r - oy) / uy
    in_x = (ox >= 0.0) & (ox <= length)  # rays parallel to a slab: inside it or never
    in_y = (oy >= -r) & (oy <= r)
    enter = np.maximum(
        np.where(ux != 0.0, np.minimum(x0, x1), np.where(in_x, -np.inf, np.inf)),
        np.where(uy != 0.0, np.minimum(y0, y1), np.where(in_y, -np.inf, np.inf)),
    )
    leave = np.minimum(
        np.where(ux != 0.0, np.maximum(x0, x1), np.where(in_x, np.inf, -np.inf)),
        np.where(uy != 0.0, np.maximum(y0, y1), np.where(in_y, np.inf, -np.inf)),
    )
    enter = np.maximum(enter, 0.0)
    t_body = np.where(has_body & (enter <= leave + 1e-9), enter, NO_HIT)
    return np.minimum(t, t_body)


def ray_halfplanes_hit(o: np.ndarray, u: np.ndarray, normals: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """First hit of ray o + t u with the convex set {x : n_k . x <= d_k for all k} (Cyrus-Beck).

    ``normals`` (K, P, d), ``offsets`` (K, P). Rows with a zero normal are padding
    and must have a positive offset. Returns 0 when ``o`` is inside, inf if no hit.
    """
    num = offsets - np.einsum("kpi,ki->kp", normals, o)  # >= 0 means o satisfies the plane
    den = np.einsum("kpi,ki->kp", normals, u)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_plane = num / den
    entering = den < 0.0
    exiting = den > 0.0
    parallel_out = (den == 0.0) & (num < 0.0)
    t_enter = np.max(np.where(entering, t_plane, -np.inf), axis=1)
    t_exit = np.min(np.where(exiting, t_plane, np.inf), axis=1)
    t_enter = np.maximum(t_enter, 0.0)
    ok = (t_enter <= t_exit + 1e-9) & ~np.any(parallel_out, axis=1)
    return np.where(ok, t_enter, NO_HIT)


# ---------------------------------------------------------------- 2D convex polygons
def polygon_sdf(p: np.ndarray, verts: np.ndarray, normals: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Signed distance from 2D points (K, 2) to convex polygons given padded (K, P, 2) vertices.

    ``normals``/``offsets`` describe the edges as half-planes n.x <= d (padding: n = 0, d = 1).
    """
    outside = _polygon_outside_distance(p, verts)
    plane = np.einsum("kpi,ki->kp", normals, p) - offsets
    plane = np.where(np.any(normals != 0.0, axis=2), plane, -np.inf)
    inside_depth = np.max(plane, axis=1)  # <= 0 inside: minus the distance to the nearest edge line
    return np.where(inside_depth <= 0.0, inside_depth, outside)


def _polygon_edge_points(p: np.ndarray, verts: np.ndarray) -> np.ndarray:
    nxt = np.roll(verts, -1, axis=1)
    e = nxt - verts
    denom = np.einsum("kpi,kpi->kp", e, e)
    t = np.einsum("kpi,kpi->kp", p[:, None, :] - verts, e) / np.where(denom > 0, denom, 1.0)
    t = np.clip(t, 0.0, 1.0)
    return verts + t[..., None] * e  # (K, P, 2)


def _polygon_outside_distance(p: np.ndarray, verts: np.ndarray) -> np.ndarray:
    q = _polygon_edge_points(p, verts)
    return np.min(_norm(q - p[:, None, :]), axis=1)


def polygon_projection(p: np.ndarray, verts: np.ndarray, normals: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Nearest point of each convex polygon to ``p`` (``p`` itself when inside)."""
    q = _polygon_edge_points(p, verts)
    d = _norm(q - p[:, None, :])
    best = q[np.arange(len(p)), np.argmin(d, axis=1)]
    plane = np.einsum("kpi,ki->kp", normals, p) - offsets
    inside = np.all(plane <= 0.0, axis=1)
    return np.where(inside[:, None], p, best)


# ---------------------------------------------------------------- 3D cylinders and boxes
def cylinder_projection(p: np.ndarray, c: np.ndarray, r: np.ndarray, z0: np.ndarray, z1: np.ndarray) -> np.ndarray:
    """Nearest point of vertical cylinders (centre c (K,2), radius r, z in [z0, z1]) to points (K, 3)."""
    d = p[:, :2] - c
    n = _norm(d)
    scale = np.where(n > r, r / np.where(n > 0, n, 1.0), 1.0)
    xy = c + d * scale[:, None]
    z = np.clip(p[:, 2], z0, z1)
    return np.concatenate([xy, z[:, None]], axis=1)


def cylinder_sdf(p: np.ndarray, c: np.ndarray, r: np.ndarray, z0: np.ndarray, z1: np.ndarray) -> np.ndarray:
    """Signed distance to vertical cylinders."""
    dr = _norm(p[:, :2] - c) - r
    dz = np.maximum(z0 - p[:, 2], p[:, 2] - z1)
    out = np.sqrt(np.maximum(dr, 0.0) ** 2 + np.maximum(dz, 0.0) ** 2)
    return out + np.minimum(np.maximum(dr, dz), 0.0)


def _to_box_frame(p: np.ndarray, c: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
    d = p - c
    x = cos * d[:, 0] + sin * d[:, 1]
    y = -sin * d[:, 0] + cos * d[:, 1]
    return np.stack([x, y, d[:, 2]], axis=1)


def box_sdf(p: np.ndarray, c: np.ndarray, h: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
    """Signed distance to boxes (centre c, half extents h, yaw given by cos/sin)."""
    q = np.abs(_to_box_frame(p, c, cos, sin)) - h
    return _norm(np.maximum(q, 0.0)) + np.minimum(np.max(q, axis=1), 0.0)


def box_projection(p: np.ndarray, c: np.ndarray, h: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
    """Nearest point of boxes to ``p`` (``p`` itself when inside)."""
    local = np.clip(_to_box_frame(p, c, cos, sin), -h, h)
    x = cos * local[:, 0] - sin * local[:, 1]
    y = sin * local[:, 0] + cos * local[:, 1]
    return c + np.stack([x, y, local[:, 2]], axis=1)


# ---------------------------------------------------------------- convex line search
_INV_PHI = (np.sqrt(5.0) - 1.0) / 2.0


def minimise_convex_on_unit_interval(
    f, n: int, iterations: int = 48, ends: tuple[np.ndarray, np.ndarray] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Golden-section minimisation of ``n`` convex functions of s in [0, 1], batched.

    ``f(s)`` maps an (n,) array of parameters to (n,) values. Returns (s_min, f_min);
    after 48 iterations the bracket is below 1e-9 of the interval. ``ends``, when
    given, are the known values ``(f(0), f(1))``.
    """
    lo = np.zeros(n)
    hi = np.ones(n)
    x1 = hi - _INV_PHI * (hi - lo)
    x2 = lo + _INV_PHI * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(iterations):
        left = f1 <= f2
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        new = np.where(left, hi - _INV_PHI * (hi - lo), lo + _INV_PHI * (hi - lo))
        fn = f(new)
        x2, f2, x1, f1 = (
            np.where(left, x1, new),
            np.where(left, f1, fn),
            np.where(left, new, x2),
            np.where(left, fn, f2),
        )
    s = (lo + hi) / 2.0
    candidates = np.stack([np.zeros(n), s, np.ones(n)])
    f_lo, f_hi = ends if ends is not None else (f(np.zeros(n)), f(np.ones(n)))
    values = np.stack([f_lo, f(s), f_hi])
    k = np.argmin(values, axis=0)
    idx = np.arange(n)
    return candidates[k, idx], values[k, idx]
