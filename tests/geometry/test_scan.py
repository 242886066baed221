"""World.radar_scan against brute-force references.

2D: exact. The reference for a bin is the nearest of (a) each obstacle's nearest point when it
lies in the bin (pymunk point queries) and (b) the first hits along a fan of rays spanning the
bin, both edges included (elementary ray casts; pymunk's ray casts as a second, upper reference),
and (c) dense boundary samples in the bin. Rays inside a bin and samples can only over-estimate.

3D: dense surface (+ volume) samples in each bin give an upper reference: the scan is never
beyond it. The scan is conservative: it may stop early by the tolerance ``c`` of
:func:`scan.trace_rays` (an obstacle up to about ``c * t`` outside a bin can be reported), so the
lower reference is the first range along any of the bin's trace rays at which an obstacle sample
comes within ``c * t + TRACE_EPS + h`` (h: the sampling resolution).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from geo_reference import (
    FILTER,
    boundary_samples_2d,
    pymunk_space,
    random_field_2d,
    random_field_3d,
    surface_samples_3d,
    volume_samples_3d,
)
from radar_avoid_gym.geometry import Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere, World
from numpy_oracle import scan  # the ray-traced approximation (its ray set and tolerance)

R = 15.0


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# ====================================================================== 2D
def ray_hits_2d(shape, p: np.ndarray, u: np.ndarray) -> np.ndarray:
    """First hit range along rays p + t u (u (N, 2) unit), p outside the shape; inf if none."""

    def circle(c, r):
        m = p - np.asarray(c)
        b = u @ m
        cc = m @ m - r * r
        disc = b * b - cc
        t = -b - np.sqrt(np.maximum(disc, 0.0))
        return np.where((disc >= 0.0) & (t >= 0.0), t, np.inf)

    def crossing(a, b):
        a, b = np.asarray(a, float), np.asarray(b, float)
        e = b - a
        w = a - p
        den = u[:, 0] * e[1] - u[:, 1] * e[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[0] * e[1] - w[1] * e[0]) / den
            s = (w[0] * u[:, 1] - w[1] * u[:, 0]) / den
        ok = (den != 0.0) & (t >= 0.0) & (s >= 0.0) & (s <= 1.0)
        return np.where(ok, t, np.inf)

    if isinstance(shape, Circle):
        return circle(shape.center, shape.radius)
    if isinstance(shape, Segment):
        a, b, r = np.asarray(shape.a), np.asarray(shape.b), shape.radius
        if r == 0.0:
            return crossing(a, b)
        e = b - a
        n = np.array([-e[1], e[0]]) / np.linalg.norm(e)
        return np.minimum.reduce(
            [circle(a, r), circle(b, r), crossing(a + r * n, b + r * n), crossing(a - r * n, b - r * n)]
        )
    v = np.asarray(shape.vertices)
    return np.minimum.reduce([crossing(v[i], v[(i + 1) % len(v)]) for i in range(len(v))])


def bin_edges(half_angle, bins):
    return -half_angle + np.arange(bins + 1) * (2 * half_angle / bins)


def rotate(e, ang):
    ang = np.asarray(ang, float)
    c, s = np.cos(ang), np.sin(ang)
    return np.stack([c * e[0] - s * e[1], s * e[0] + c * e[1]], axis=-1)


def signed_angle(e, y):
    return np.arctan2(e[0] * y[..., 1] - e[1] * y[..., 0], y @ e)


def scan_reference_2d(shapes, made, samples, p, e, half_angle, bins, n_fan=12):
    """(exact reference, pymunk fan reference) per bin."""
    edges = bin_edges(half_angle, bins)
    near = []  # (distance, angle) of each obstacle's nearest point
    for m in made:
        info = m.point_query(tuple(p))
        y = np.asarray(info.point) - p
        near.append((info.distance, signed_angle(e, y)))
    rel = samples - p
    s_dist = np.linalg.norm(rel, axis=1)
    s_ang = signed_angle(e, rel)
    space = made[0].space
    exact, fan_pm = np.full(bins, R), np.full(bins, R)
    for k in range(bins):
        lo, hi = edges[k], edges[k + 1]
        u = rotate(e, np.linspace(lo, hi, n_fan))
        t = np.min([ray_hits_2d(s, p, u) for s in shapes], axis=0)
        best = min(R, float(t.min()))
        for d, a in near:
            if lo <= a <= hi and d <= R:
                best = min(best, d)
        inb = (s_ang >= lo) & (s_ang <= hi) & (s_dist <= R)
        if inb.any():
            best = min(best, float(s_dist[inb].min()))
        exact[k] = best
        for uu in u[:: max(1, n_fan // 6)]:
            hit = space.segment_query_first(tuple(p), tuple(p + R * uu), 0.0, FILTER)
            if hit is not None:
                fan_pm[k] = min(fan_pm[k], hit.alpha * R)
    return exact, fan_pm


@pytest.mark.slow
@pytest.mark.parametrize("bins", [1, 2, 3, 5])
@pytest.mark.parametrize("fov_deg", [10, 40, 90, 170])
def test_scan_2d_exact_vs_reference(fov_deg, bins):
    rng = np.random.default_rng(fov_deg * 10 + bins)
    shapes = random_field_2d(rng, n=22, size=30.0)
    world = World(2, shapes)
    space, made = pymunk_space(shapes)
    samples = np.concatenate([boundary_samples_2d(s, 0.05) for s in shapes])
    half = math.radians(fov_deg) / 2
    m = 24
    pts = []
    while len(pts) < m:
        q = rng.uniform(-5.0, 35.0, 2)
        if world.clearance(q[None])[0] > 1e-3:
            pts.append(q)
    pts = np.array(pts)
    axes = unit(rng.normal(size=(m, 2)))
    for i in range(0, m, 2):  # aim half of them near an obstacle
        axes[i] = unit(samples[rng.integers(len(samples))] + rng.normal(scale=0.5, size=2) - pts[i])
    got = world.radar_scan(pts, axes, R, half, bins)
    assert got.shape == (m, bins)
    seen = 0
    for i in range(m):
        exact, fan_pm = scan_reference_2d(shapes, made, samples, pts[i], axes[i], half, bins)
        np.testing.assert_allclose(got[i], exact, rtol=0, atol=1e-6)
        assert np.all(got[i] <= fan_pm + 1e-6)
        seen += np.sum(exact < R)
    assert seen > m * bins // 4  # the fields are dense enough for the test to mean something


@pytest.mark.slow
def test_scan_2d_degenerate_alignments():
    """Axis-aligned walls, rays along walls and through corners: still the exact reference."""
    shapes = [
        Segment((2.0, 0.0), (10.0, 0.0), 0.0),  # collinear with the +x axis from the origin
        Segment((5.0, 3.0), (5.0, 8.0), 0.0),
        Segment((-6.0, 2.0), (-6.0, -2.0), 0.5),
        Polygon.rectangle((0.0, 7.0), 4.0, 2.0),  # corners at (+-2, 6) and (+-2, 8)
        Circle((0.0, -6.0), 1.0),
    ]
    world = World(2, shapes)
    space, made = pymunk_space(shapes)  # keep the space alive: shapes hold a weak reference
    samples = np.concatenate([boundary_samples_2d(s, 0.05) for s in shapes])
    pts = np.array([[0.0, 0.0], [0.0, 3.0], [-3.0, 0.0], [0.0, 0.3], [-4.0, 4.0], [1.0, -2.0], [-6.0, 5.0]])
    for fov, bins in ((90, 1), (90, 2), (90, 4), (10, 1), (170, 5), (40, 3)):
        half = math.radians(fov) / 2
        for e in ([1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], unit([1.0, 1.0]), unit([-1.0, 1.0])):
            e = np.asarray(e)
            got = world.radar_scan(pts, np.tile(e, (len(pts), 1)), R, half, bins)
            for i, p in enumerate(pts):
                exact, _ = scan_reference_2d(shapes, made, samples, p, e, half, bins)
                np.testing.assert_allclose(got[i], exact, rtol=0, atol=1e-6, err_msg=f"{p} {e} {fov} {bins}")
    # a ray along a zero-thickness wall sees its end
    got = world.radar_scan([[0.0, 0.0]], [[1.0, 0.0]], R, math.radians(1.0), 1)
    np.testing.assert_allclose(got, [[2.0]], atol=1e-12)


def test_scan_2d_bins_order_right_to_left_and_edges():
    # axis +x; a post on the right (negative y) and one on the left
    world = World(2, [Circle((8.0, -2.0), 0.3), Circle((5.0, 1.5), 0.3)])
    got = world.radar_scan([[0.0, 0.0]], [[1.0, 0.0]], R, math.radians(20), 2)[0]
    np.testing.assert_allclose(got, [math.hypot(8.0, -2.0) - 0.3, math.hypot(5.0, 1.5) - 0.3], atol=1e-12)
    # an obstacle straddling the axis shows in both bins at the range where the axis (the shared edge) meets it
    world = World(2, [Segment((6.0, -3.0), (6.0, 3.0), 0.0)])
    got = world.radar_scan([[0.0, 0.0]], [[1.0, 0.0]], R, math.radians(20), 2)[0]
    np.testing.assert_allclose(got, [6.0, 6.0], atol=1e-12)


@pytest.mark.parametrize(
    "shape",
    [
        Circle((0.0, 0.0), 1.0),
        Segment((-1.0, 0.0), (1.0, 0.0), 0.0),
        Segment((-1.0, 0.0), (1.0, 0.0), 0.3),
        Polygon.rectangle((0.0, 0.0), 2.0, 1.0, 0.3),
    ],
    ids=lambda s: type(s).__name__ + str(getattr(s, "radius", "")),
)
def test_scan_2d_behind_beyond_range_inside(shape):
    world = World(2, [shape])
    half = math.radians(85)  # a 170 deg field of view
    # behind: vehicle 2 m past the obstacle, looking away
    got = world.radar_scan([[2.0, 1.5], [2.0, -1.5], [0.0, 3.0]], [[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]], R, half, 3)
    np.testing.assert_array_equal(got, np.full((3, 3), R))
    # beyond range, straight ahead
    got = world.radar_scan([[-R - 1.5, 0.0]], [[1.0, 0.0]], R, math.radians(20), 1)
    np.testing.assert_array_equal(got, [[R]])
    got = world.radar_scan([[-R + 0.5, 0.0]], [[1.0, 0.0]], R, math.radians(20), 1)
    assert got[0, 0] < R
    # inside: every bin reads 0
    got = world.radar_scan([[0.0, 0.0]], [[0.0, 1.0]], R, math.radians(20), 5)
    np.testing.assert_array_equal(got, np.zeros((1, 5)))


def test_scan_2d_empty_and_far():
    world = World(2, [Circle((0.0, 0.0), 1.0)])
    np.testing.assert_array_equal(World(2, []).radar_scan([[0.0, 0.0]], [[1.0, 0.0]], R, 0.3, 3), np.full((1, 3), R))
    d = -math.sqrt(0.5)
    np.testing.assert_array_equal(world.radar_scan([[500.0, 500.0]], [[d, d]], R, 0.3, 2), np.full((1, 2), R))
    assert world.radar_scan(np.zeros((0, 2)), np.zeros((0, 2)), R, 0.3, 2).shape == (0, 2)


# ====================================================================== 3D
def frame(e):
    """Independent left (h) and up vectors: h = unit(z x e), y when e is vertical."""
    h = np.cross([0.0, 0.0, 1.0], e)
    h = np.array([0.0, 1.0, 0.0]) if np.linalg.norm(h) < 1e-9 else h / np.linalg.norm(h)
    return h, np.cross(e, h)


def in_bins_3d(y, e, half_angle, bins):
    """Bin index of each relative point (N, 3) inside the cone, -1 outside; and its range."""
    h, _ = frame(e)
    d = np.linalg.norm(y, axis=1)
    along = y @ e
    inside = along >= d * math.cos(half_angle) - 1e-12 * d  # the rim itself is in the cone
    psi = np.arctan2(y @ h, along)
    b = np.clip(np.floor((psi + half_angle) / (2 * half_angle / bins)).astype(int), 0, bins - 1)
    return np.where(inside, b, -1), d


def upper_reference_3d(samples, p, e, half_angle, bins, ground):
    """Per bin: nearest sample in the bin (>= the true nearest range), R when none."""
    y = samples - p
    y = y[(np.abs(y) <= R).all(axis=1)]
    b, d = in_bins_3d(y, e, half_angle, bins)
    out = np.full(bins, R)
    ok = (b >= 0) & (d <= R)
    np.minimum.at(out, b[ok], d[ok])
    if ground:
        # ground: the in-bin direction with the steepest descent, from a dense grid of directions
        h, up = frame(e)
        local, bd = _direction_grid(half_angle, bins)
        dz = local @ np.array([e[2], h[2], up[2]])
        down = dz < 0
        t = np.where(down, p[2] / np.where(down, -dz, 1.0), np.inf)
        keep = (bd >= 0) & (t <= R)
        np.minimum.at(out, bd[keep], t[keep])
    return out


_GRIDS: dict = {}


def _direction_grid(half_angle, bins):
    """Directions filling the cone, as (e, h, u) coefficients, and their bins (cached)."""
    key = (half_angle, bins)
    if key not in _GRIDS:
        th, ph = np.meshgrid(np.linspace(0.0, half_angle, 121), np.linspace(0.0, 2 * np.pi, 721), indexing="ij")
        th, ph = th.ravel(), ph.ravel()
        local = np.stack([np.cos(th), np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph)], axis=1)
        bd, _ = in_bins_3d(local, np.array([1.0, 0.0, 0.0]), half_angle, bins)  # psi is frame-free
        _GRIDS[key] = (local, bd)
    return _GRIDS[key]


def lower_reference_3d(samples, p, e, half_angle, bins, h_res, ground):
    """Per bin: the earliest range at which any trace ray of the bin could stop (see module doc)."""
    coef, mask, c = scan.trace_rays(half_angle, bins)
    hh, up = frame(e)
    rays = coef[:, 0:1] * e + coef[:, 1:2] * hh + coef[:, 2:3] * up
    E = scan.TRACE_EPS + h_res
    y = samples - p
    d = np.linalg.norm(y, axis=1)
    # a sample can stop a ray (|y - t r| <= c t + E, t <= R) only within range (1 + c) R + E and
    # within angle asin((c |y| + E) / ((1 - c) |y|)) of a ray, itself within the cone
    spread = np.arcsin(np.clip((c * d + E) / ((1 - c) * np.maximum(d, 1e-12)), 0.0, 1.0))
    ang = np.arccos(np.clip((y @ e) / np.maximum(d, 1e-12), -1.0, 1.0))
    y = y[(d <= (1 + c) * R + E + 1e-9) & (ang <= half_angle + spread + 1e-6)]
    tau = np.full(len(rays), np.inf)
    if len(y):
        a = y @ rays.T + c * E  # (N, K)
        yy = (y * y).sum(axis=1)[:, None]
        disc = a * a - (1 - c * c) * (yy - E * E)
        t1 = (a - np.sqrt(np.maximum(disc, 0.0))) / (1 - c * c)
        t1 = np.where((disc >= 0) & (a > 0), t1, np.inf)
        t1 = np.where(yy <= E * E, 0.0, t1)
        tau = t1.min(axis=0)
    if ground and bins > 1:  # traced: a ray stops once its altitude is below c t + TRACE_EPS
        slope = c - rays[:, 2]
        tg = np.where(slope > 0, (p[2] - scan.TRACE_EPS) / np.where(slope > 0, slope, 1.0), np.inf)
        tau = np.minimum(tau, np.maximum(tg, 0.0))
    low = np.array([tau[mask[:, k]].min() for k in range(bins)])
    # obstacle points inside the bin are reported exactly: a sample within h_res of the true nearest
    # point lies within angle asin(h_res / (|y| - h_res)) of the bin (a superset test: cone, then slice)
    y = samples - p
    d = np.linalg.norm(y, axis=1)
    if h_res > 0 and len(y):
        delta = np.arcsin(np.clip(h_res / np.maximum(d - h_res, 1e-12), 0.0, 1.0))
        ang = np.arccos(np.clip((y @ e) / np.maximum(d, 1e-12), -1.0, 1.0))
        psi = np.arctan2(y @ hh, y @ e)
        reach = half_angle + delta
        dpsi = np.where(reach < np.pi / 2 - 1e-3, delta / np.cos(np.minimum(reach, np.pi / 2 - 1e-3)), np.inf)
        near = (ang <= reach) & (d <= R + h_res)
        w = 2 * half_angle / bins
        for k in range(bins):
            lo, hi = -half_angle + k * w, -half_angle + (k + 1) * w
            sel = near & (psi >= lo - dpsi) & (psi <= hi + dpsi)
            if sel.any():
                low[k] = min(low[k], float(d[sel].min()) - h_res)
    if ground and bins == 1:  # exact: along the steepest generator (or straight down)
        theta_down = math.acos(max(-1.0, min(1.0, -e[2])))
        g = theta_down - half_angle
        t = p[2] if g <= 0 else (p[2] / math.cos(g) if g < math.pi / 2 else np.inf)
        low = np.minimum(low, t - 1e-9)
    return np.minimum(low, R)


def dense_samples(shapes, h):
    return np.concatenate([surface_samples_3d(s, h) for s in shapes] + [volume_samples_3d(s, 4 * h) for s in shapes])


def random_rays_3d(rng, world, m, lo, hi):
    pts = []
    while len(pts) < m:
        q = rng.uniform(lo, hi)
        if world.clearance(q[None])[0] > 0.05:
            pts.append(q)
    axes = unit(rng.normal(size=(m, 3)) * [1.0, 1.0, 0.6])
    return np.array(pts), axes


H3 = 0.05  # surface sampling resolution (every surface point within H3 of a sample)
H3_FIELD = 0.1  # coarser for the mixed fields: the lower reference accounts for it


@pytest.mark.slow
@pytest.mark.parametrize("fov_deg", [10, 40, 90, 170])
def test_scan_3d_spheres_one_bin_exact(fov_deg):
    rng = np.random.default_rng(fov_deg)
    shapes = [Sphere(tuple(rng.uniform([0, 0, 1], [14, 14, 8])), float(rng.uniform(0.3, 1.8))) for _ in range(7)]
    world = World(3, shapes, ground=False)
    samples = dense_samples(shapes, H3)
    half = math.radians(fov_deg) / 2
    pts, axes = random_rays_3d(rng, world, 30, [-3, -3, 0], [17, 17, 9])
    # aim half of them at a sphere, slightly off-centre
    for i in range(0, 30, 2):
        target = np.asarray(shapes[i % 7].center) + rng.normal(scale=2.0, size=3)
        axes[i] = unit(target - pts[i])
    got = world.radar_scan(pts, axes, R, half, 1)[:, 0]
    seen = 0
    for i in range(30):
        up_ref = upper_reference_3d(samples, pts[i], axes[i], half, 1, False)[0]
        # a sample within H3 of the true nearest point lies in the cone widened by asin(H3 / range)
        y = samples - pts[i]
        d = np.linalg.norm(y, axis=1)
        widen = np.arcsin(np.clip(H3 / np.maximum(d - H3, 1e-9), 0.0, 1.0))
        cosang = np.clip((y @ axes[i]) / d, -1.0, 1.0)
        wide = (np.arccos(cosang) <= half + widen) & (d <= R + H3)
        low_ref = min(R, float(d[wide].min()) - H3) if wide.any() else R
        assert got[i] <= up_ref + 1e-6
        assert got[i] >= low_ref - 1e-9
        seen += up_ref < R
    assert seen >= 10


@pytest.mark.slow
@pytest.mark.parametrize("bins", [1, 2, 3, 5])
@pytest.mark.parametrize("fov_deg", [10, 40, 90, 170])
def test_scan_3d_bounded_approximation(fov_deg, bins):
    rng = np.random.default_rng(1000 + fov_deg * 10 + bins)
    shapes = random_field_3d(rng, n=7, size=14.0)
    world = World(3, shapes, ground=True)
    samples = dense_samples(shapes, H3_FIELD)
    half = math.radians(fov_deg) / 2
    m = 10
    pts, axes = random_rays_3d(rng, world, m, [-3, -3, 0.3], [17, 17, 9])
    for i in range(0, m, 2):
        axes[i] = unit(rng.uniform([0, 0, 0], [14, 14, 8]) - pts[i])
    axes[1] = [0.0, 0.0, -1.0]  # vertical axes use h = y
    axes[3] = [0.0, 0.0, 1.0]
    got = world.radar_scan(pts, axes, R, half, bins)
    seen = 0
    for i in range(m):
        up_ref = upper_reference_3d(samples, pts[i], axes[i], half, bins, True)
        low_ref = lower_reference_3d(samples, pts[i], axes[i], half, bins, H3_FIELD, True)
        assert np.all(got[i] <= up_ref + 1e-6), (i, got[i], up_ref)  # never beyond the obstacle
        assert np.all(got[i] >= low_ref - 1e-9), (i, got[i], low_ref)
        # the spec's bound, which the above implies
        assert np.all(got[i] <= 1.02 * up_ref + 0.05)
        assert np.all(got[i] <= R)
        seen += np.sum(up_ref < R)
    assert seen >= m * bins // 3


def test_trace_rays_tolerance_covers_the_bin_boundaries():
    """Every boundary direction of a bin is within angle 2 asin(c / 2) of one of the bin's rays."""
    for fov in (10, 40, 90, 170):
        half = math.radians(fov) / 2
        for bins in (1, 2, 3, 5):
            coef, mask, c = scan.trace_rays(half, bins)
            assert np.allclose(np.linalg.norm(coef, axis=1), 1.0)
            assert mask.shape == (len(coef), bins) and np.all(mask.sum(axis=0) > 0)
            assert np.all(coef[:, 0] >= math.cos(half) - 1e-12)  # rays lie in the cone
            # dense boundary directions: rim, and the planes between slices
            phi = np.linspace(0.0, 2 * np.pi, 4000)
            rim = np.stack(
                [np.full_like(phi, math.cos(half)), math.sin(half) * np.cos(phi), math.sin(half) * np.sin(phi)], 1
            )
            pts = [rim]
            w = 2 * half / bins
            for k in range(1, bins):
                psi = -half + k * w
                eta_max = math.acos(min(1.0, math.cos(half) / math.cos(psi)))
                eta = np.linspace(-eta_max, eta_max, 400)
                pts.append(np.stack([np.cos(eta) * math.cos(psi), np.cos(eta) * math.sin(psi), np.sin(eta)], 1))
            bd = np.concatenate(pts)
            psi = np.arctan2(bd[:, 1], bd[:, 0])
            limit = 2 * math.asin(c / 2) + 1e-9
            for k in range(bins):
                lo, hi = -half + k * w, -half + (k + 1) * w
                sel = bd[(psi >= lo - 1e-12) & (psi <= hi + 1e-12)]
                ang = np.arccos(np.clip(sel @ coef[mask[:, k]].T, -1.0, 1.0)).min(axis=1)
                assert ang.max() <= limit


def test_radar_frame_3d_is_right_handed_and_left_pointing():
    rng = np.random.default_rng(0)
    e = unit(np.concatenate([rng.normal(size=(50, 3)), [[0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0]]]))
    h, u = scan.radar_frame_3d(e)
    for k in range(len(e)):
        hh, uu = frame(e[k])
        np.testing.assert_allclose(h[k], hh, atol=1e-12)
        np.testing.assert_allclose(u[k], uu, atol=1e-12)
        np.testing.assert_allclose(np.cross(e[k], h[k]), u[k], atol=1e-12)
        assert abs(h[k, 2]) < 1e-12  # h is horizontal


@pytest.mark.slow
def test_scan_3d_ground_only():
    world = World(3, [], ground=True)
    rng = np.random.default_rng(3)
    m = 40
    pts = np.concatenate([rng.uniform(-5, 5, (m, 2)), rng.uniform(0.2, 12.0, (m, 1))], axis=1)
    axes = unit(rng.normal(size=(m, 3)) - [0.0, 0.0, 0.5])
    axes[0] = [0.0, 0.0, -1.0]
    axes[1] = [0.0, 0.0, 1.0]
    for fov in (10, 40, 170):
        half = math.radians(fov) / 2
        got1 = world.radar_scan(pts, axes, R, half, 1)[:, 0]
        for i in range(m):
            up_ref = upper_reference_3d(np.zeros((0, 3)), pts[i], axes[i], half, 1, True)[0]
            low_ref = lower_reference_3d(np.zeros((0, 3)), pts[i], axes[i], half, 1, 0.0, True)[0]
            assert low_ref - 1e-9 <= got1[i] <= up_ref + 1e-6
            assert got1[i] >= up_ref * (1 - 1e-3) - 1e-9  # the dense-direction reference is fine
        for bins in (2, 3):
            got = world.radar_scan(pts, axes, R, half, bins)
            for i in range(m):
                up_ref = upper_reference_3d(np.zeros((0, 3)), pts[i], axes[i], half, bins, True)
                low_ref = lower_reference_3d(np.zeros((0, 3)), pts[i], axes[i], half, bins, 0.0, True)
                assert np.all(got[i] <= up_ref + 1e-6) and np.all(got[i] >= low_ref - 1e-9)
            # the bins tile the cone and never read beyond the truth, which one bin gives exactly
            assert np.all(got.min(axis=1) <= got1 + 1e-6)
    # looking up never sees the ground; straight down sees it at the altitude
    np.testing.assert_array_equal(world.radar_scan([[0, 0, 3.0]], [[0, 0, 1.0]], R, 0.3, 3), [[R, R, R]])
    np.testing.assert_allclose(world.radar_scan([[0, 0, 3.0]], [[0, 0, -1.0]], R, 0.3, 1), [[3.0]], atol=1e-12)


SOLIDS = [
    Sphere((0.0, 0.0, 5.0), 1.0),
    Capsule((-2.0, 0.0, 5.0), (2.0, 0.0, 5.5), 0.5),
    Cylinder((0.0, 0.0), 1.0, 0.0, 10.0),
    Box((0.0, 0.0, 5.0), (1.0, 2.0, 3.0), 0.5),
]


@pytest.mark.parametrize("shape", SOLIDS, ids=lambda s: type(s).__name__)
def test_scan_3d_inside_behind_and_beyond_range(shape):
    grounded = World(3, [shape], ground=True)
    world = World(3, [shape], ground=False)
    for bins in (1, 3):
        np.testing.assert_array_equal(
            grounded.radar_scan([[0.0, 0.0, 5.0]], [[1.0, 0.0, 0.0]], R, 0.35, bins), np.zeros((1, bins))
        )
        np.testing.assert_array_equal(
            world.radar_scan([[0.0, 0.0, 5.0]], [[0.0, 1.0, 0.0]], R, 0.35, bins), np.zeros((1, bins))
        )
        # below ground also reads 0
        np.testing.assert_array_equal(
            grounded.radar_scan([[30.0, 0.0, -0.5]], [[1.0, 0.0, 0.0]], R, 0.35, bins), np.zeros((1, bins))
        )
        # behind: beyond the obstacle's far side, looking away
        for d in ([1.0, 0.0, 0.0], [0.0, -1.0, 0.0], unit([1.0, 1.0, 0.0])):
            d = np.asarray(d)
            p = np.array([0.0, 0.0, 5.0]) + 7.0 * d
            got = world.radar_scan([p], [d], R, math.radians(20), bins)
            np.testing.assert_array_equal(got, np.full((1, bins), R))
        # straight ahead but beyond range (and clear of the ground) -> nothing; within range -> seen
        p = np.array([-R - 4.0, 0.0, 5.0])
        np.testing.assert_array_equal(
            world.radar_scan([p], [[1.0, 0.0, 0.0]], R, math.radians(10), bins), np.full((1, bins), R)
        )
        got = world.radar_scan([p + [6.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]], R, math.radians(10), bins)
        assert got.min() < R and np.all(got <= R)


def test_scan_3d_obstacle_clear_of_a_bin_leaves_it_empty():
    """An obstacle farther outside a bin than the tolerance angle is not reported in it."""
    half = math.radians(45)
    bins = 3
    _, _, c = scan.trace_rays(half, bins)
    margin = math.asin(c) + 0.05  # radians beyond the bin boundary
    # the right bin spans psi in [-45, -15] deg; put a box at psi = -30 deg, 10 m ahead, small
    psi = math.radians(-30)
    centre = 10.0 * np.array([math.cos(psi), -math.sin(psi) * -1.0, 0.0])
    centre = 10.0 * np.array([math.cos(psi), math.sin(psi), 0.0]) + [0.0, 0.0, 20.0]
    size = 10.0 * math.tan(math.radians(15) - margin) / 2.0
    world = World(3, [Box(tuple(centre), (size, size, size), 0.0)], ground=False)
    got = world.radar_scan([[0.0, 0.0, 20.0]], [[1.0, 0.0, 0.0]], R, half, bins)[0]
    h_left = np.cross([0, 0, 1.0], [1.0, 0, 0])  # +y is left: psi = -30 deg is to the right (bin 0)
    assert h_left[1] == 1.0
    assert got[0] < R
    np.testing.assert_array_equal(got[1:], [R, R])


@pytest.mark.parametrize("dim", [2, 3])
def test_scan_on_stacked_worlds_matches_separate(dim):
    rng = np.random.default_rng(70 + dim)
    make = random_field_2d if dim == 2 else random_field_3d
    worlds = [World(dim, make(rng, n=int(rng.integers(1, 12)), size=20.0)) for _ in range(3)] + [World(dim, [])]
    stacked = World.stack(worlds)
    m = 40
    lo = [-3.0] * dim
    hi = [23.0] * dim
    if dim == 3:
        lo[2], hi[2] = 0.5, 9.0
    pts = rng.uniform(lo, hi, (m, dim))
    axes = unit(rng.normal(size=(m, dim)))
    idx = rng.integers(len(worlds), size=m)
    for bins in (1, 3):
        got = stacked.radar_scan(pts, axes, R, math.radians(25), bins, world_index=idx)
        ref = np.concatenate(
            [worlds[idx[k]].radar_scan(pts[k : k + 1], axes[k : k + 1], R, math.radians(25), bins) for k in range(m)]
        )
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
        assert np.sum(ref < R) > 3
