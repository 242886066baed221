"""World.swept_collision: against pymunk's segment queries, elementary geometry, and tunnelling cases."""

from __future__ import annotations

import numpy as np
import pytest

from geo_reference import FILTER, first_contact_2d, path_margin_2d, pymunk_space, random_field_2d, random_field_3d
from radar_avoid_gym.geometry import Box, Capsule, Circle, Cylinder, Segment, Sphere, World
from radar_avoid_gym.geometry.world import CONTACT_TOLERANCE

# Contact is "distance <= radius + CONTACT_TOLERANCE" (it makes zero-thickness walls solid), so the
# first contact may come CONTACT_TOLERANCE metres of approach earlier than the exact one.


def fraction_tolerance(length: float, approach_cos: float) -> float:
    """Allowed |fraction - exact fraction|: 1e-6, plus the contact tolerance converted to a fraction."""
    return 1e-6 + 1.01 * CONTACT_TOLERANCE / (length * approach_cos)


def random_paths_2d(rng, world, n, radius, lo=-5.0, hi=35.0, max_len=12.0):
    """Segments starting outside every obstacle (by more than radius)."""
    starts, ends = [], []
    while len(starts) < n:
        a = rng.uniform(lo, hi, 2)
        if world.clearance(a[None])[0] <= radius + 1e-6:
            continue
        d = rng.normal(size=2)
        d *= rng.uniform(0.05, max_len) / np.linalg.norm(d)
        starts.append(a)
        ends.append(a + d)
    return np.array(starts), np.array(ends)


@pytest.mark.slow
@pytest.mark.parametrize("radius", [0.0, 0.05, 0.4])
@pytest.mark.parametrize("seed", range(2))
def test_swept_2d_matches_pymunk_segment_query(seed, radius):
    rng = np.random.default_rng(seed)
    shapes = random_field_2d(rng, n=25)
    world = World(2, shapes)
    space, _ = pymunk_space(shapes)
    p0, p1 = random_paths_2d(rng, world, 200, radius)
    hit, frac = world.swept_collision(p0, p1, radius)
    n_hit = n_checked = n_pymunk_late = 0
    for k in range(len(p0)):
        margin = min(path_margin_2d(s, p0[k], p1[k], radius) for s in shapes)
        if abs(margin) < 1e-7:
            continue  # tangent within rounding: either answer is right
        n_checked += 1
        ref_hit = margin < 0.0
        pm = space.segment_query(tuple(p0[k]), tuple(p1[k]), radius, FILTER)
        assert ref_hit == (len(pm) > 0), (k, margin)
        assert hit[k] == ref_hit, (k, margin)
        if ref_hit:
            n_hit += 1
            first = space.segment_query_first(tuple(p0[k]), tuple(p1[k]), radius, FILTER)
            exact = min(first_contact_2d(s, p0[k], p1[k], radius) for s in shapes)
            d = p1[k] - p0[k]
            # pymunk's capsule query can miss a contact on an end cap when the path starts
            # beside the segment's end (it then reports a later hit on a face): it is never earlier
            assert exact <= first.alpha + 1e-9
            n_pymunk_late += first.alpha > exact + 1e-9
            assert frac[k] <= exact + 1e-9  # never later than the exact contact
            c_exact = p0[k] + exact * d
            normal = np.asarray(first.normal) if abs(first.alpha - exact) <= 1e-9 else None
            if normal is not None:
                approach = abs(float(np.dot(normal, d))) / np.linalg.norm(d)
                if approach > 0.05:  # not grazing: the first contact is well conditioned
                    assert abs(frac[k] - first.alpha) <= fraction_tolerance(np.linalg.norm(d), approach), (
                        k,
                        frac[k],
                        first.alpha,
                    )
            assert np.linalg.norm(p0[k] + frac[k] * d - c_exact) <= 1e-3  # even when grazing
            contact = p0[k] + frac[k] * d
            c = world.clearance(contact[None])[0]
            assert radius - 1e-9 <= c <= radius + CONTACT_TOLERANCE + 1e-9
        else:
            assert frac[k] == 1.0
    assert n_checked > 160 and 20 < n_hit < n_checked - 20  # both outcomes are exercised
    assert n_pymunk_late <= 0.05 * n_hit


def test_first_contact_point_is_at_contact_distance():
    rng = np.random.default_rng(4)
    shapes = random_field_3d(rng, n=12, size=15.0)
    world = World(3, shapes, ground=True)
    p0 = rng.uniform([-2, -2, 0.5], [17, 17, 9], (300, 3))
    p1 = p0 + rng.normal(scale=4.0, size=(300, 3))
    radius = 0.2
    outside = world.clearance(p0) > radius + 1e-6
    p0, p1 = p0[outside], p1[outside]
    hit, frac = world.swept_collision(p0, p1, radius)
    assert 20 < hit.sum() < len(hit) - 20
    # at the first contact the clearance equals the radius; before it the path is free
    contact = p0[hit] + frac[hit, None] * (p1[hit] - p0[hit])
    np.testing.assert_allclose(world.clearance(contact), radius, atol=1e-6)
    s = np.linspace(0.0, 1.0, 401)
    for k in range(len(p0)):
        end = frac[k] if hit[k] else 1.0
        pts = p0[k] + (s * end)[:, None] * (p1[k] - p0[k])
        step = end * np.linalg.norm(p1[k] - p0[k]) / 400
        c = world.clearance(pts)
        # 1-Lipschitz along the path: the sampled minimum is within half a step of the true minimum
        assert np.all(c[:-1] > radius - 1e-9) or not hit[k]
        if not hit[k]:
            assert c.min() - step / 2 > radius - 1e-9 or c.min() > radius


@pytest.mark.parametrize("radius", [0.0, 0.15])
def test_swept_3d_agrees_with_sampled_clearance(radius):
    """hit <=> min clearance along the path <= radius (the clearance is tested separately)."""
    rng = np.random.default_rng(12)
    shapes = random_field_3d(rng, n=15, size=15.0)
    world = World(3, shapes, ground=True)
    n, k_s = 120, 401
    p0 = rng.uniform([-2, -2, 0.2], [17, 17, 9], (n, 3))
    p1 = p0 + rng.normal(scale=3.0, size=(n, 3))
    hit, _ = world.swept_collision(p0, p1, radius)
    s = np.linspace(0.0, 1.0, k_s)
    pts = p0[:, None, :] + s[None, :, None] * (p1 - p0)[:, None, :]
    c = world.clearance(pts.reshape(-1, 3), max_distance=5.0).reshape(n, k_s).min(axis=1)
    step = np.linalg.norm(p1 - p0, axis=1) / (k_s - 1)
    must_hit = c <= radius
    must_miss = c - step / 2 > radius + 1e-9  # 1-Lipschitz between samples
    assert np.all(hit[must_hit]) and not np.any(hit[must_miss])
    assert must_hit.sum() > 20 and must_miss.sum() > 20
    assert (must_hit | must_miss).sum() > 0.9 * n


# ------------------------------------------------------------------ no tunnelling
V_MAX = 3.0


@pytest.mark.parametrize("radius", [0.0, 0.1])
def test_no_tunnelling_through_zero_thickness_wall(radius):
    world = World(2, [Segment((0.0, -50.0), (0.0, 50.0), 0.0)])
    rng = np.random.default_rng(1)
    n = 400
    dt = rng.uniform(1e-3, 0.2, n)
    step = V_MAX * dt
    step[:50] = 50.0  # huge steps too
    ang = rng.uniform(-1.2, 1.2, n)  # heading within 69 deg of the wall normal
    d = step[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    before = rng.uniform(0.0, 1.0, n)  # the wall crossing happens at this fraction of the step
    x0 = -before * d[:, 0]
    # start clear of the wall by more than the radius
    x0 = np.minimum(x0, -radius - 1e-4)
    p0 = np.stack([x0, rng.uniform(-10.0, 10.0, n)], axis=1)
    p1 = p0 + d
    p1[:, 0] = np.maximum(p1[:, 0], 1e-6)  # the end is past the wall
    hit, frac = world.swept_collision(p0, p1, radius)
    assert hit.all()
    s_ref = (-radius - p0[:, 0]) / (p1[:, 0] - p0[:, 0])
    tol = 1e-6 + 1.01 * CONTACT_TOLERANCE / (p1[:, 0] - p0[:, 0])  # approach speed along the normal
    assert np.all(np.abs(frac - s_ref) <= tol)
    assert np.all(frac <= s_ref + 1e-9)
    # the contact point is on the near side of the wall
    assert np.all(p0[:, 0] + frac * (p1[:, 0] - p0[:, 0]) <= -radius + 1e-12)
    # a path that stops 1e-3 m short of contact does not collide
    p1_short = p0 + (p1 - p0) * ((-radius - 1e-3 - p0[:, 0]) / (p1[:, 0] - p0[:, 0]))[:, None]
    keep = p0[:, 0] < -radius - 1e-3
    hit, frac = world.swept_collision(p0[keep], p1_short[keep], radius)
    assert not hit.any() and np.all(frac == 1.0)
    # nor one passing 1e-3 m beyond the end of the wall
    q0 = np.array([[-1.0, 50.0 + radius + 1e-3]])
    assert not world.swept_collision(q0, q0 + [[2.0, 0.0]], radius)[0][0]
    assert world.swept_collision(q0 - [[0.0, 2e-3]], q0 + [[2.0, -2e-3]], radius)[0][0]


def _crossing_paths_3d(rng, n, offset, step):
    """Paths whose closest approach to the x axis is ``offset`` m at x in (-4, 4), inside the path."""
    u = rng.normal(size=(n, 3))
    u[:, 0] *= 0.5
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    nrm = np.cross([1.0, 0.0, 0.0], u)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    x = rng.uniform(-4.0, 4.0, n)
    s0 = rng.uniform(0.05, 0.95, n)
    mid = np.stack([x, np.zeros(n), np.zeros(n)], axis=1) + offset * nrm
    p0 = mid - (s0 * step)[:, None] * u
    return p0, p0 + step[:, None] * u


@pytest.mark.parametrize("vehicle_radius", [0.0, 0.05])
def test_no_tunnelling_through_thin_wire(vehicle_radius):
    wire = 0.01
    rng = np.random.default_rng(2)
    n = 300
    step = V_MAX * rng.uniform(1e-3, 0.2, n)
    step[:40] = 50.0
    for base in ([0.0, 0.0, 5.0], [10.0, -3.0, 2.0]):
        world = World(
            3, [Capsule((base[0] - 5.0, base[1], base[2]), (base[0] + 5.0, base[1], base[2]), wire)], ground=True
        )
        contact = wire + vehicle_radius
        for offset, expect in ((contact - 1e-3, True), (0.0, True), (contact + 1e-3, False)):
            p0, p1 = _crossing_paths_3d(rng, n, offset, step)
            # keep the ground out of it
            p0, p1 = p0 + base, p1 + base
            ok = np.minimum(p0[:, 2], p1[:, 2]) > vehicle_radius + 1e-3
            hit, _ = world.swept_collision(p0[ok], p1[ok], vehicle_radius)
            assert ok.sum() > 100
            assert np.all(hit == expect), (offset, expect)


@pytest.mark.parametrize("vehicle_radius", [0.0, 0.1])
def test_no_tunnelling_through_thin_box(vehicle_radius):
    yaw = 0.4
    half = 0.005
    world = World(3, [Box((0.0, 0.0, 5.0), (half, 20.0, 20.0), yaw)], ground=False)
    normal = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    rng = np.random.default_rng(3)
    n = 400
    step = V_MAX * rng.uniform(1e-3, 0.2, n)
    step[:50] = 50.0
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    u = np.where((u @ normal)[:, None] < 0, -u, u)
    u = u[(u @ normal) > 0.3]
    step = step[: len(u)]
    along = u @ normal
    contact = half + vehicle_radius
    # cross the slab: start before it, end after it
    start_depth = rng.uniform(contact + 1e-4, contact + 0.5, len(u))
    centre = rng.uniform(-3.0, 3.0, (len(u), 3)) * [0.0, 1.0, 1.0]
    tangential = centre - (centre @ normal)[:, None] * normal + [0.0, 0.0, 5.0]
    p0 = tangential - start_depth[:, None] * normal
    length = np.maximum(step, (start_depth + contact + 1e-3) / along)
    p1 = p0 + length[:, None] * u
    hit, frac = world.swept_collision(p0, p1, vehicle_radius)
    assert hit.all()
    s_ref = (start_depth - contact) / (length * along)
    assert np.all(np.abs(frac - s_ref) <= 1e-6 + 1.01 * CONTACT_TOLERANCE / (length * along))
    assert np.all(frac <= s_ref + 1e-9)
    # stopping 1e-3 m short of contact is no collision
    short = p0 + ((start_depth - contact - 1e-3) / along)[:, None] * u
    assert not world.swept_collision(p0, short, vehicle_radius)[0].any()


def test_ground_contact_and_starting_inside():
    world = World(3, [Sphere((0.0, 0.0, 5.0), 1.0)], ground=True)
    p0 = np.array([[10.0, 0.0, 2.0], [10.0, 0.0, 2.0], [0.0, 0.0, 5.5], [10.0, 0.0, 2.0]])
    p1 = np.array([[10.0, 0.0, -1.0], [12.0, 0.0, 0.35], [3.0, 0.0, 5.0], [12.0, 0.0, 1.0]])
    hit, frac = world.swept_collision(p0, p1, 0.3)
    np.testing.assert_array_equal(hit, [True, False, True, False])
    np.testing.assert_allclose(frac, [(2.0 - 0.3) / 3.0, 1.0, 0.0, 1.0], atol=1e-12)
    # a 2D world and a point that does not move
    w2 = World(2, [Circle((0.0, 0.0), 1.0)])
    hit, frac = w2.swept_collision([[0.5, 0.0], [3.0, 0.0]], [[0.5, 0.0], [3.0, 0.0]], 0.0)
    np.testing.assert_array_equal(hit, [True, False])
    np.testing.assert_array_equal(frac, [0.0, 1.0])


@pytest.mark.parametrize("dim", [2, 3])
def test_swept_on_stacked_worlds_matches_separate(dim):
    rng = np.random.default_rng(30 + dim)
    make = random_field_2d if dim == 2 else random_field_3d
    worlds = [World(dim, make(rng, n=int(rng.integers(1, 15)), size=20.0)) for _ in range(3)] + [World(dim, [])]
    stacked = World.stack(worlds)
    m = 150
    p0 = rng.uniform(-2.0, 22.0, (m, dim))
    if dim == 3:
        p0[:, 2] = rng.uniform(0.3, 9.0, m)
    p1 = p0 + rng.normal(scale=3.0, size=(m, dim))
    idx = rng.integers(len(worlds), size=m)
    hit, frac = stacked.swept_collision(p0, p1, 0.1, world_index=idx)
    for k in range(m):
        h, f = worlds[idx[k]].swept_collision(p0[k : k + 1], p1[k : k + 1], 0.1)
        assert hit[k] == h[0]
        assert abs(frac[k] - f[0]) <= 1e-12
    assert 5 < hit.sum() < m - 5


def test_other_3d_kinds_no_tunnelling_with_huge_steps():
    world = World(3, [Cylinder((0.0, 0.0), 0.05, 0.0, 10.0), Sphere((20.0, 0.0, 5.0), 0.05)], ground=False)
    rng = np.random.default_rng(6)
    for target in ([0.0, 0.0, 5.0], [20.0, 0.0, 5.0]):
        d = rng.normal(size=(100, 3)) * [1.0, 1.0, 0.2]
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        s0 = rng.uniform(0.1, 0.9, 100)
        p0 = np.asarray(target) - (s0 * 50.0)[:, None] * d
        hit, frac = world.swept_collision(p0, p0 + 50.0 * d, 0.0)
        assert hit.all()
        assert np.all(frac < s0)
