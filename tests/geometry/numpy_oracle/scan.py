"""Radar scan geometry: the nearest obstacle point inside each angular bin of a sector / cone.

Conventions. The radar sits at the vehicle position; its axis ``e`` is a unit
vector; ``half_angle`` alpha is half the full field of view (radians); the
field of view is split into ``bins`` equal angular slices. Bin 0 is the
rightmost slice (most clockwise seen from above), bin ``bins - 1`` the
leftmost. A bin reports the distance from the vehicle to the nearest
obstacle point inside its slice and within ``max_range``, or ``max_range``
when there is none ("nothing").

2D (exact). For a convex obstacle the nearest point inside a wedge is either
the obstacle's nearest point (when it lies inside the wedge) or the first hit
along one of the wedge's two edge rays. Each bin is such a wedge.

3D. A bin is the part of the cone whose lateral angle psi = atan2(d.h, d.e)
falls in the bin's slice, with h = unit(z x e) (left of the axis; when the
axis is vertical, h = y). With one bin that is the whole round cone.

* Spheres and the ground are exact with one bin: the nearest point inside the
  cone is the obstacle's nearest point if that lies inside, otherwise the
  first hit along the cone generator closest to it (the generator in the
  plane of the axis and the sphere centre; the steepest descending generator
  for the ground).
* Everything else (capsules of nonzero length, cylinders, boxes; and all
  shapes when ``bins > 1``) uses the bounded approximation below.

The approximation. If an obstacle's nearest point lies in the bin, it is
exact. Otherwise the bin's nearest point p* lies on the bin's boundary (the
cone surface and the planes between slices). A fixed set of rays
(:func:`trace_rays`) covers that boundary so that every boundary point at
range t is within ``c * t`` of a ray of its bin (``c`` is the chord of the
largest angular gap between neighbouring rays, twice what half a gap needs:
about 0.067 for the default 40 deg cone with one bin). Each ray stops at the
first range t where a candidate obstacle comes within ``c * t`` of it (its
signed distance drops to ``c * t``, to within ``TRACE_EPS``): each (ray,
obstacle) pair is marched by Newton steps on the convex function
``sdf(t u) - c t``, which never pass its first zero, and is dropped once that
function rises (it cannot fall again) or passes the range. The ground (bins >
1) is a plane: its zero is solved directly. Hence the reported range is never
beyond the true nearest range (p*'s ray stops at or before |p*|); the price
is that an obstacle up to about ``c * t`` outside the bin (about 4 deg at the
default) may be reported. A pair still undecided after
:data:`MAX_TRACE_STEPS` steps (near-tangent rays) reports its current range,
which is conservative.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from . import kernels as K

#: Ray samples on the cone rim (3D approximation).
RING_RAYS = 32
#: Absolute tolerance of the ray marching, metres.
TRACE_EPS = 1e-3
#: Newton step cap per (ray, obstacle) pair; an unresolved pair reports its current range.
MAX_TRACE_STEPS = 64


def radar_scan(
    world, w: np.ndarray, p: np.ndarray, e: np.ndarray, max_range: float, half_angle: float, bins: int
) -> np.ndarray:
    """Ranges (M, bins) for radars at ``p`` (M, dim) with unit axes ``e`` in worlds ``w``."""
    if world.dim == 2:
        return _scan_2d(world, w, p, e, max_range, half_angle, bins)
    return _scan_3d(world, w, p, e, max_range, half_angle, bins)


def _rotate_2d(u: np.ndarray, angle: float | np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * u[..., 0] - s * u[..., 1], s * u[..., 0] + c * u[..., 1]], axis=-1)


def _sector_boxes_2d(
    p: np.ndarray, e: np.ndarray, max_range: float, half_angle: float
) -> tuple[np.ndarray, np.ndarray]:
    """x-y boxes bounding each sector (apex plus the arc, padded for the sampling of the arc)."""
    angles = np.linspace(-half_angle, half_angle, 9)
    rim = p[:, None, :] + max_range * _rotate_2d(e[:, None, :], angles[None, :])
    pad = max_range * (1.0 - np.cos((angles[1] - angles[0]) / 2.0)) + 1e-9
    lo = np.minimum(rim.min(axis=1), p) - pad
    hi = np.maximum(rim.max(axis=1), p) + pad
    return lo, hi


def _ray_hits_2d(world, o: np.ndarray, u: np.ndarray, ids: np.ndarray) -> np.ndarray:
    out = np.empty(len(ids))
    caps, poly = world._kinds
    m = ids < caps.stop
    if m.any():
        i = ids[m]
        out[m] = K.ray_capsule_hit_2d(o[m], u[m], world.caps_a[i], world.caps_b[i], world.caps_r[i])
    m = ~m
    if m.any():
        i = ids[m] - poly.start
        out[m] = K.ray_halfplanes_hit(o[m], u[m], world.poly_n[i], world.poly_d[i])
    return out


def _scan_2d(world, w, p, e, max_range, half_angle, bins):
    out = np.full((len(p), bins), max_range)
    if world.n_obstacles == 0 or len(p) == 0:
        return out
    lo, hi = _sector_boxes_2d(p, e, max_range, half_angle)
    q, ids = world.candidates(w, lo, hi)
    if len(q) == 0:
        return out
    o, axis = p[q], e[q]
    width = 2.0 * half_angle / bins
    # obstacle nearest points that fall inside a bin
    near = world.pair_projection(o, ids) - o
    dist = np.hypot(near[:, 0], near[:, 1])
    ang = np.arctan2(axis[:, 0] * near[:, 1] - axis[:, 1] * near[:, 0], np.einsum("ij,ij->i", axis, near))
    seen = (np.abs(ang) <= half_angle) & (dist <= max_range)
    b = np.clip(np.floor((ang + half_angle) / width).astype(np.int64), 0, bins - 1)
    # first hits along the bin edges, all edges in one batch; edge k bounds bins k - 1 and k
    n = len(q)
    edge_dirs = np.concatenate([_rotate_2d(axis, -half_angle + k * width) for k in range(bins + 1)])
    t = _ray_hits_2d(world, np.tile(o, (bins + 1, 1)), edge_dirs, np.tile(ids, bins + 1))
    edge = np.repeat(np.arange(bins + 1), n)
    ok = t <= max_range
    left = ok & (edge > 0)  # the edge's bin on its right (k - 1)
    right = ok & (edge < bins)
    qq = np.tile(q, bins + 1)
    rows = np.concatenate([q[seen], qq[left], qq[right]])
    cols = np.concatenate([b[seen], edge[left] - 1, edge[right]])
    np.minimum.at(out, (rows, cols), np.concatenate([dist[seen], t[left], t[right]]))
    inside = dist <= 0.0
    out[q[inside]] = 0.0
    return out


# ---------------------------------------------------------------------- 3D
def radar_frame_3d(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left (h) and up (u) unit vectors completing the radar axis ``e`` (M, 3) to a right-handed frame."""
    z = np.array([0.0, 0.0, 1.0])
    h = np.cross(z, e)
    n = np.linalg.norm(h, axis=1)
    vertical = n < 1e-9
    h = np.where(vertical[:, None], np.array([0.0, 1.0, 0.0]), h / np.where(vertical, 1.0, n)[:, None])
    u = np.cross(e, h)
    return h, u


@lru_cache(maxsize=32)
def trace_rays(half_angle: float, bins: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Ray directions in the radar frame (e, h, u) coefficients (K, 3), their bin mask (K, bins), tolerance c.

    Rays: RING_RAYS on the cone rim, and across each plane between slices as many
    rays as keep their spacing no wider than the rim's.
    """
    a = half_angle
    phi = np.linspace(0.0, 2.0 * np.pi, RING_RAYS, endpoint=False)
    ring = np.stack([np.full_like(phi, np.cos(a)), np.sin(a) * np.cos(phi), np.sin(a) * np.sin(phi)], axis=1)
    width = 2.0 * a / bins
    psi_ring = np.arctan2(ring[:, 1], ring[:, 0])
    ring_bin = np.clip(np.floor((psi_ring + a) / width).astype(np.int64), 0, bins - 1)
    dirs = [ring]
    masks = [np.eye(bins, dtype=bool)[ring_bin]]
    ring_gap = float(np.arccos(np.clip(ring[0] @ ring[1], -1.0, 1.0)))
    gaps = [ring_gap]
    for k in range(1, bins):
        psi = -a + k * width
        eta_max = np.arccos(np.clip(np.cos(a) / np.cos(psi), -1.0, 1.0))
        n_fan = int(np.ceil(2.0 * eta_max / ring_gap)) + 1
        eta = np.linspace(-eta_max, eta_max, n_fan)
        fan = np.stack([np.cos(eta) * np.cos(psi), np.cos(eta) * np.sin(psi), np.sin(eta)], axis=1)
        m = np.zeros((n_fan, bins), dtype=bool)
        m[:, k - 1] = m[:, k] = True
        dirs.append(fan)
        masks.append(m)
        gaps.append(float(eta[1] - eta[0]))
    gap = max(gaps)
    # a boundary point is within half a gap (angle) of a ray of its own bin; the ring/fan joints
    # are shared rays, so the ring gap bounds points near the joints too
    c = 2.0 * np.sin(gap / 2.0)
    return np.concatenate(dirs), np.concatenate(masks), float(c)


def _cone_boxes_3d(p, e, h, u, max_range, half_angle):
    phi = np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False)
    ca, sa = np.cos(half_angle), np.sin(half_angle)
    rim = (
        ca * e[:, None, :]
        + sa * (np.cos(phi)[None, :, None] * h[:, None, :] + np.sin(phi)[None, :, None] * u[:, None, :])
    ) * max_range
    pts = np.concatenate([rim, (max_range * e)[:, None, :], np.zeros_like(p)[:, None, :]], axis=1)
    pad = max_range * (1.0 - ca) + max_range * sa * (1.0 - np.cos(np.pi / 16)) + 1e-9
    lo = p[:, :2] + pts[..., :2].min(axis=1) - pad
    hi = p[:, :2] + pts[..., :2].max(axis=1) + pad
    return lo, hi


def _scan_3d(world, w, p, e, max_range, half_angle, bins):
    m_count = len(p)
    out = np.full((m_count, bins), max_range)
    if m_count == 0:
        return out
    h, up = radar_frame_3d(e)
    width = 2.0 * half_angle / bins
    cos_a = np.cos(half_angle)

    def bin_of(d: np.ndarray, axis: np.ndarray, left: np.ndarray) -> np.ndarray:
        psi = np.arctan2(np.einsum("ij,ij->i", d, left), np.einsum("ij,ij->i", d, axis))
        return np.clip(np.floor((psi + half_angle) / width).astype(np.int64), 0, bins - 1)

    if world.n_obstacles:
        lo, hi = _cone_boxes_3d(p, e, h, up, max_range, half_angle)
        q, ids = world.candidates(w, lo, hi)
    else:
        q = ids = np.zeros(0, dtype=np.int64)
    trace_q, trace_ids = q, ids
    inside_q = np.zeros(0, dtype=np.int64)
    if len(q):
        o = p[q]
        near = world.pair_projection(o, ids) - o
        dist = np.linalg.norm(near, axis=1)
        inside = dist <= 0.0
        inside_q = q[inside]
        cosang = np.einsum("ij,ij->i", near, e[q]) / np.where(dist > 0, dist, 1.0)
        in_cone = (cosang >= cos_a) & (dist <= max_range) & ~inside
        np.minimum.at(out, (q[in_cone], bin_of(near[in_cone], e[q][in_cone], h[q][in_cone])), dist[in_cone])
        if bins == 1:
            sphere = world.is_sphere[ids] & ~in_cone & ~inside
            if sphere.any():
                qs, ids_s = q[sphere], ids[sphere]
                c_rel = world.caps_a[ids_s] - p[qs]
                t = _generator_hit(
                    e[qs],
                    c_rel,
                    half_angle,
                    lambda g: K.ray_sphere_hit(np.zeros_like(g), g, c_rel, world.caps_r[ids_s]),
                )
                ok = t <= max_range
                np.minimum.at(out[:, 0], qs[ok], t[ok])
            keep = ~in_cone & ~inside & ~world.is_sphere[ids]
        else:
            keep = ~inside
        trace_q, trace_ids = q[keep], ids[keep]
    trace_ground = world.ground and bins > 1
    if world.ground:
        z = p[:, 2]
        below = z <= 0.0
        out[below] = 0.0
        if bins == 1:
            down = np.array([0.0, 0.0, -1.0])
            straight = (e @ down >= cos_a) & (z <= max_range) & ~below
            out[straight, 0] = np.minimum(out[straight, 0], z[straight])
            rest = ~straight & ~below
            if rest.any():
                g = _steepest_generator(e[rest], half_angle)
                t = np.where(g[:, 2] < 0.0, z[rest] / np.where(g[:, 2] < 0.0, -g[:, 2], 1.0), np.inf)
                out[rest, 0] = np.minimum(out[rest, 0], np.where(t <= max_range, t, max_range))
    if len(trace_q) or trace_ground:
        _trace(world, p, e, h, up, out, trace_q, trace_ids, trace_ground, max_range, half_angle, bins)
    out[inside_q] = 0.0
    return out


def _steepest_generator(e: np.ndarray, half_angle: float) -> np.ndarray:
    """The cone generator (unit) with the most negative z for axes ``e`` (M, 3)."""
    down = np.array([0.0, 0.0, -1.0])
    perp = down - (e @ down)[:, None] * e
    n = np.linalg.norm(perp, axis=1)
    perp = np.where(n[:, None] > 1e-12, perp / np.where(n > 1e-12, n, 1.0)[:, None], 0.0)
    return np.cos(half_angle) * e + np.sin(half_angle) * perp


def _generator_hit(e: np.ndarray, c_rel: np.ndarray, half_angle: float, hit) -> np.ndarray:
    """Hit along the cone generator in the plane of axis ``e`` and relative centre ``c_rel``."""
    perp = c_rel - np.einsum("ij,ij->i", c_rel, e)[:, None] * e
    n = np.linalg.norm(perp, axis=1)
    perp = perp / np.where(n > 1e-12, n, 1.0)[:, None]
    g = np.cos(half_angle) * e + np.sin(half_angle) * perp
    return hit(g)


def _trace(world, p, e, h, up, out, q, ids, ground, max_range, half_angle, bins):
    """The bin-boundary rays of :func:`trace_rays`, each stopped where an obstacle comes within c t (module doc).

    Every (ray, candidate obstacle) pair is marched on its own: g(t) = sdf(o + t u) - c t is convex
    in t for a convex obstacle, so a tangent (Newton) step from below never passes its first zero,
    and once g rises it never comes back. A ray stops at the nearest of its pairs' stops.
    """
    coef, mask, c = trace_rays(half_angle, bins)
    queries = np.arange(len(p)) if ground else np.unique(q)
    slot = np.full(len(p), -1, dtype=np.int64)
    slot[queries] = np.arange(len(queries))
    nq, nr = len(queries), len(coef)
    dirs = (
        coef[None, :, 0:1] * e[queries][:, None, :]
        + coef[None, :, 1:2] * h[queries][:, None, :]
        + coef[None, :, 2:3] * up[queries][:, None, :]
    )  # (nq, nr, 3)
    stop = np.full(nq * nr, np.inf)  # range at which each ray stops, inf: it does not within range
    if len(q):
        pair = np.repeat(np.arange(len(q)), nr)
        key = slot[q][pair] * nr + np.tile(np.arange(nr), len(q))  # the ray of each (pair, ray) job
        origin = p[q][pair]
        u = dirs.reshape(-1, 3)[key]
        job_ids = ids[pair]
        t = np.zeros(len(key))
        live = np.arange(len(key))
        for _ in range(MAX_TRACE_STEPS):
            tl, ul = t[live], u[live]
            x = origin[live] + tl[:, None] * ul
            diff = x - world.pair_projection(x, job_ids[live])
            dist = np.sqrt(np.einsum("ij,ij->i", diff, diff))
            g = dist - c * tl
            done = g <= TRACE_EPS
            slope = np.einsum("ij,ij->i", diff, ul) / np.where(dist > 0.0, dist, 1.0) - c
            falling = slope < 0.0
            t_next = tl + g / np.where(falling, -slope, 1.0)
            go = ~done & falling & (t_next <= max_range)
            np.minimum.at(stop, key[live[done]], tl[done])
            live = live[go]
            t[live] = t_next[go]
            if not len(live):
                break
        np.minimum.at(stop, key[live], t[live])  # still undecided: the current range (conservative)
    r = stop.reshape(nq, nr)
    if ground:
        # the altitude z + t u_z falls below c t + TRACE_EPS; its (linear) zero is where it meets c t
        z = p[queries, 2][:, None]
        rise = c - dirs[..., 2]
        t_ground = np.where(rise > 0.0, z / np.where(rise > 0.0, rise, 1.0), np.inf)
        r = np.minimum(r, np.where(z <= TRACE_EPS, 0.0, t_ground))
    r = np.where(r <= max_range, r, np.inf)
    per_bin = np.min(np.where(mask[None, :, :], r[:, :, None], np.inf), axis=1)  # (nq, bins)
    out[queries] = np.minimum(out[queries], np.minimum(per_bin, max_range))
