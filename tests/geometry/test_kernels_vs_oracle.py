"""The compiled kernels against the former numpy implementation (``numpy_oracle``), to 1e-9.

Random 2D and 3D fields (points, thin walls, polygons, spheres, wires, cylinders, boxes),
query points anywhere including inside obstacles, every bin count 1..5 and several vehicle
radii. The oracle's 3D scan is the former ray-traced approximation, which never reports a
range beyond the true one: the exact scan (cone3d) must never read below it.
"""

from __future__ import annotations

import numpy as np
import pytest
from geo_reference import random_field_2d, random_field_3d
from numpy_oracle import OracleWorld

from radar_avoid_gym.geometry import Circle, Cylinder, Sphere, World, scan3d

TOL = 1e-9


def _field(dim, seed, points=False):
    rng = np.random.default_rng(seed)
    if dim == 2:
        shapes = random_field_2d(rng, n=30, size=40.0)
        if points:
            shapes += [Circle(tuple(rng.uniform(0, 40, 2)), 0.0) for _ in range(10)]
    else:
        shapes = random_field_3d(rng, n=14, size=30.0)
        if points:
            shapes += [Sphere(tuple(rng.uniform([0, 0, 1], [30, 30, 8])), 0.0) for _ in range(5)]
            shapes += [Cylinder(tuple(rng.uniform(0, 30, 2)), 0.0, 0.0, 6.0) for _ in range(5)]
    return rng, shapes


def _queries(rng, dim, shapes, m=300, size=40.0):
    lo = [-5.0] * dim
    hi = [size + 5.0] * (2) + ([10.0] if dim == 3 else [])
    pts = rng.uniform(lo[:dim], hi[:dim], (m, dim))
    # some points exactly inside obstacles (their centres)
    inside = []
    for s in shapes[:20]:
        c = getattr(s, "center", None)
        if c is not None:
            c = np.asarray(c, float)
            if len(c) == 2 and dim == 3:
                c = np.append(c, s.z_min + 0.5 * (s.z_max - s.z_min))
            inside.append(c)
    return np.concatenate([pts, np.asarray(inside).reshape(-1, dim)])


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clearance_equals_oracle(dim, seed):
    rng, shapes = _field(dim, seed, points=True)
    world, oracle = World(dim, shapes), OracleWorld(dim, shapes)
    pts = _queries(rng, dim, shapes)
    np.testing.assert_allclose(world.clearance(pts), oracle.clearance(pts), rtol=0, atol=TOL)
    for cap in (0.0, 3.0, 15.0):
        np.testing.assert_allclose(
            world.clearance(pts, max_distance=cap), oracle.clearance(pts, max_distance=cap), rtol=0, atol=TOL
        )


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("radius", [0.0, 0.3, 1.5])
def test_swept_equals_oracle(dim, seed, radius):
    rng, shapes = _field(dim, seed, points=True)
    world, oracle = World(dim, shapes), OracleWorld(dim, shapes)
    p0 = _queries(rng, dim, shapes, m=250)
    step = rng.normal(size=p0.shape) * rng.choice([0.05, 1.0, 10.0], size=(len(p0), 1))
    p1 = p0 + step
    if dim == 3:
        p1[:, 2] = np.maximum(p1[:, 2], -1.0)
    h, f = world.swept_collision(p0, p1, radius)
    ho, fo = oracle.swept_collision(p0, p1, radius)
    np.testing.assert_array_equal(h, ho)
    np.testing.assert_allclose(f, fo, rtol=0, atol=TOL)
    assert h.any() and not h.all()


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("bins", [1, 2, 3, 4, 5])
def test_scan_2d_equals_oracle(seed, bins):
    rng, shapes = _field(2, seed, points=True)
    world, oracle = World(2, shapes), OracleWorld(2, shapes)
    p = _queries(rng, 2, shapes)
    ang = rng.uniform(-np.pi, np.pi, len(p))
    e = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    for half in (np.radians(20.0), np.radians(60.0)):
        got = world.radar_scan(p, e, 15.0, half, bins)
        ref = oracle.radar_scan(p, e, 15.0, half, bins)
        np.testing.assert_allclose(got, ref, rtol=0, atol=TOL)
    assert (got < 15.0).any() and (got == 15.0).any() and (got == 0.0).any()


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("bins", [1, 2, 3])
def test_scan_3d_against_oracle(seed, bins):
    rng, shapes = _field(3, seed, points=True)
    world, oracle = World(3, shapes), OracleWorld(3, shapes)
    p = _queries(rng, 3, shapes, m=200, size=30.0)
    e = rng.normal(size=p.shape)
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    got = world.radar_scan(p, e, 15.0, np.radians(20.0), bins)
    ref = oracle.radar_scan(p, e, 15.0, np.radians(20.0), bins)
    assert scan3d.EXACT
    assert np.all(got >= ref - 1e-6)
    assert np.mean(np.abs(got - ref) < 1e-3) > 0.5  # and mostly the same (the rest: the approximation's early returns)
    assert (got < 15.0).any() and (got == 15.0).any()


@pytest.mark.parametrize("dim", [2, 3])
def test_stacked_slots_equal_separate_worlds(dim):
    worlds = [World(dim, _field(dim, s)[1]) for s in range(3)]
    stacked = World.stack(worlds)
    rng = np.random.default_rng(5)
    pts = rng.uniform(0, 30, (90, dim))
    w = np.repeat(np.arange(3), 30)
    ref = np.concatenate([worlds[k].clearance(pts[w == k]) for k in range(3)])
    np.testing.assert_array_equal(stacked.clearance(pts, world_index=w), ref)


def test_cone_box_holds_the_cone():
    rng = np.random.default_rng(3)
    for _ in range(200):
        e = rng.normal(size=3)
        e /= np.linalg.norm(e)
        p = rng.uniform(-10, 10, 3)
        half = rng.uniform(0.05, 1.4)
        xlo, ylo, xhi, yhi = scan3d.cone_box(p, e, 15.0, half)
        # dense directions inside the cone, at every range up to 15 m
        u = rng.normal(size=(4000, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        u = u[u @ e >= np.cos(half)]
        x = p + u * rng.uniform(0, 15.0, (len(u), 1))
        assert np.all((x[:, 0] >= xlo) & (x[:, 0] <= xhi) & (x[:, 1] >= ylo) & (x[:, 1] <= yhi))
