"""World.clearance against pymunk (2D), dense surface samples (3D) and brute force (large fields)."""

from __future__ import annotations

import numpy as np
import pymunk
import pytest

from geo_reference import (
    FILTER,
    contains_3d,
    pymunk_space,
    random_field_2d,
    random_field_3d,
    surface_samples_3d,
)
from radar_avoid_gym.geometry import Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere, World


def pymunk_distances(space: pymunk.Space, pts: np.ndarray) -> np.ndarray:
    out = []
    for p in pts:
        info = space.point_query_nearest(tuple(p), 1e6, FILTER)
        out.append(np.inf if info is None else info.distance)
    return np.asarray(out)


def points_near(shapes, rng, n_random: int, lo: float, hi: float) -> np.ndarray:
    """Uniform points plus points near and inside every shape."""
    pts = [rng.uniform(lo, hi, (n_random, 2))]
    for s in shapes:
        if isinstance(s, Circle):
            c = np.asarray(s.center)
        elif isinstance(s, Segment):
            c = (np.asarray(s.a) + np.asarray(s.b)) / 2
        else:
            c = np.mean(s.vertices, axis=0)
        pts.append(c + rng.normal(scale=1.0, size=(6, 2)))
    return np.concatenate(pts)


# ------------------------------------------------------------------ 2D vs pymunk
@pytest.mark.parametrize("seed", range(4))
def test_clearance_2d_matches_pymunk(seed):
    rng = np.random.default_rng(seed)
    shapes = random_field_2d(rng, n=30)
    space, _ = pymunk_space(shapes)
    pts = points_near(shapes, rng, 300, -10.0, 40.0)
    ref = pymunk_distances(space, pts)
    for cell in (0.7, 5.0, 100.0):
        world = World(2, shapes, cell_size=cell)
        got = world.clearance(pts)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
    assert np.any(ref < 0), "the sample must include points inside obstacles"


def test_clearance_2d_single_kinds_inside_and_outside():
    shapes = [
        Circle((0.0, 0.0), 1.5),
        Segment((5.0, -2.0), (7.0, 3.0), 0.4),
        Polygon(((10, 0), (13, 0), (12, 2), (10.5, 2.5))),
    ]
    rng = np.random.default_rng(7)
    for s in shapes:
        space, _ = pymunk_space([s])
        pts = rng.uniform(-3.0, 16.0, (400, 2))
        ref = pymunk_distances(space, pts)
        np.testing.assert_allclose(World(2, [s]).clearance(pts), ref, atol=1e-9, rtol=0)


def test_from_pymunk_round_trip_moved_rotated_static_body():
    rng = np.random.default_rng(3)
    space = pymunk.Space()
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    body.position = (7.0, -3.0)
    body.angle = 0.7
    shapes = [
        pymunk.Circle(body, 1.0, (2.0, 1.0)),
        pymunk.Segment(body, (-3.0, 0.0), (3.0, 4.0), 0.2),
        pymunk.Segment(body, (0.0, -4.0), (4.0, -4.0), 0.0),
        pymunk.Poly(body, [(5.0, 0.0), (7.0, 0.0), (7.0, 2.0), (5.5, 3.0)]),
    ]
    space.add(body, *shapes, pymunk.Circle(space.static_body, 0.5, (-6.0, 2.0)))
    sensor = pymunk.Circle(space.static_body, 3.0, (0.0, 12.0))
    sensor.sensor = True
    space.add(sensor)
    world = World.from_pymunk(space)
    assert world.dim == 2 and len(world.shapes) == 5  # the sensor is skipped
    pts = rng.uniform(-12.0, 20.0, (500, 2))
    ref = []
    for p in pts:
        infos = [s.point_query(tuple(p)) for s in space.shapes if not s.sensor]
        ref.append(min(i.distance for i in infos))
    np.testing.assert_allclose(world.clearance(pts), ref, atol=1e-9, rtol=0)
    # and the primitives rebuild the same pymunk answers from scratch
    space2, _ = pymunk_space(world.shapes)
    np.testing.assert_allclose(pymunk_distances(space2, pts), ref, atol=1e-9, rtol=0)


def test_from_pymunk_rejects_dynamic_bodies_and_rounded_polygons():
    space = pymunk.Space()
    body = pymunk.Body(1.0, 1.0)
    space.add(body, pymunk.Circle(body, 1.0))
    with pytest.raises(ValueError, match="static"):
        World.from_pymunk(space)
    space = pymunk.Space()
    space.add(pymunk.Poly(space.static_body, [(0, 0), (1, 0), (0, 1)], radius=0.1))
    with pytest.raises(ValueError, match="rounded"):
        World.from_pymunk(space)


# ------------------------------------------------------------------ 3D vs dense sampling
SHAPES_3D = [
    Sphere((1.0, 2.0, 3.0), 1.2),
    Capsule((0.0, 0.0, 1.0), (3.0, 1.0, 4.0), 0.5),
    Capsule((-1.0, 2.0, 2.0), (2.0, -1.0, 2.5), 0.0),  # a zero-radius wire
    Capsule((1.0, 1.0, 1.0), (1.0, 1.0, 1.0), 0.8),  # degenerate: a sphere
    Cylinder((0.5, -0.5), 0.9, 0.5, 4.0),
    Box((1.0, 1.0, 2.0), (1.5, 0.6, 1.0), 0.6),
    Box((0.0, 0.0, 1.0), (0.05, 2.0, 1.0), -1.1),  # a thin wall
]


def signed_sampled_distance(shape, pts: np.ndarray, h: float) -> np.ndarray:
    s = surface_samples_3d(shape, h)
    d = np.sqrt(((pts[:, None, :] - s[None, :, :]) ** 2).sum(axis=2)).min(axis=1)
    return np.where(contains_3d(shape, pts), -d, d)


@pytest.mark.parametrize("shape", SHAPES_3D, ids=lambda s: type(s).__name__)
def test_clearance_3d_matches_dense_surface_sampling(shape):
    rng = np.random.default_rng(11)
    h = 0.04
    s = surface_samples_3d(shape, 0.2)
    lo, hi = s.min(axis=0) - 1.0, s.max(axis=0) + 1.0
    pts = np.concatenate(
        [rng.uniform(lo, hi, (150, 3)), s[rng.integers(len(s), size=40)] + rng.normal(scale=0.15, size=(40, 3))]
    )
    ref = signed_sampled_distance(shape, pts, h)
    got = World(3, [shape], ground=False).clearance(pts)
    # every surface point is within h of a sample: |true - sampled| <= h, and the sampled
    # distance can only over-estimate the magnitude
    assert np.all(np.abs(got - ref) <= h + 1e-12)
    assert np.all(np.abs(got) <= np.abs(ref) + 1e-9)
    assert np.all(np.sign(got[np.abs(ref) > h]) == np.sign(ref[np.abs(ref) > h]))


@pytest.mark.slow
def test_clearance_3d_field_with_ground_is_min_over_shapes_and_altitude():
    rng = np.random.default_rng(5)
    shapes = random_field_3d(rng, n=10, size=12.0)
    world = World(3, shapes, ground=True)
    pts = rng.uniform([-2, -2, -1.0], [14, 14, 10.0], (120, 3))
    h = 0.05
    per_shape = np.stack([signed_sampled_distance(s, pts, h) for s in shapes])
    ref = np.minimum(per_shape.min(axis=0), pts[:, 2])
    got = world.clearance(pts)
    assert np.all(np.abs(got - ref) <= h + 1e-12)
    below = pts[:, 2] < 0
    assert np.all(got[below] <= pts[below, 2] + 1e-12)
    # without ground the altitude does not count
    got_air = World(3, shapes, ground=False).clearance(pts)
    assert np.all(np.abs(got_air - per_shape.min(axis=0)) <= h + 1e-12)


def test_empty_worlds():
    pts2 = np.array([[0.0, 0.0], [1e3, -5.0]])
    assert np.all(np.isinf(World(2, []).clearance(pts2)))
    np.testing.assert_array_equal(World(2, []).clearance(pts2, max_distance=4.0), [4.0, 4.0])
    pts3 = np.array([[0.0, 0.0, 3.0], [5.0, 5.0, -2.0], [1.0, 1.0, 40.0]])
    np.testing.assert_array_equal(World(3, []).clearance(pts3), pts3[:, 2])
    np.testing.assert_array_equal(World(3, []).clearance(pts3, max_distance=10.0), [3.0, -2.0, 10.0])
    assert np.all(np.isinf(World(3, [], ground=False).clearance(pts3)))


# ------------------------------------------------------------------ max_distance
@pytest.mark.parametrize("dim", [2, 3])
def test_max_distance_caps_and_is_otherwise_exact(dim):
    rng = np.random.default_rng(21 + dim)
    shapes = random_field_2d(rng, n=40, size=60.0) if dim == 2 else random_field_3d(rng, n=40, size=60.0)
    world = World(dim, shapes, cell_size=4.0)
    hi = [70.0, 70.0] if dim == 2 else [70.0, 70.0, 12.0]
    lo = [-10.0] * dim
    pts = rng.uniform(lo, hi, (400, dim))
    exact = world.clearance(pts)
    for cap in (0.0, 0.3, 2.0, 7.5, 25.0):
        capped = world.clearance(pts, max_distance=cap)
        np.testing.assert_array_equal(capped, np.minimum(exact, cap))
    # an infinite cap is no cap
    np.testing.assert_array_equal(world.clearance(pts, max_distance=np.inf), exact)


def test_max_distance_rejects_nan_and_negative():
    world = World(2, [Circle((0.0, 0.0), 1.0)])
    for bad in (np.nan, -1.0):
        with pytest.raises(ValueError, match="max_distance"):
            world.clearance([[3.0, 0.0]], max_distance=bad)


def test_clearance_far_outside_the_region_is_exact():
    world = World(2, [Circle((0.0, 0.0), 1.0), Segment((10.0, 0.0), (10.0, 10.0), 0.0)], cell_size=1.0)
    pts = np.array([[1e4, 3.0], [-500.0, -500.0], [10.0, 300.0]])
    ref = np.array([1e4 - 10.0, np.hypot(500, 500) - 1.0, 290.0])
    np.testing.assert_allclose(world.clearance(pts), ref, rtol=1e-12)
    # with a cap, the same far points read the cap
    np.testing.assert_array_equal(world.clearance(pts, max_distance=15.0), [15.0, 15.0, 15.0])


# ------------------------------------------------------------------ stacked worlds
@pytest.mark.parametrize("dim", [2, 3])
def test_stack_answers_like_separate_worlds(dim):
    rng = np.random.default_rng(40 + dim)
    make = random_field_2d if dim == 2 else random_field_3d
    worlds = [World(dim, make(rng, n=int(rng.integers(1, 20)), size=25.0)) for _ in range(4)]
    worlds.append(World(dim, []))  # an empty world in the stack
    stacked = World.stack(worlds)
    assert stacked.n_worlds == len(worlds)
    m = 200
    pts = rng.uniform(-5.0, 30.0, (m, dim))
    idx = rng.integers(len(worlds), size=m)
    for cap in (None, 6.0):
        got = stacked.clearance(pts, world_index=idx, max_distance=cap)
        ref = np.array([worlds[i].clearance(p[None], max_distance=cap)[0] for p, i in zip(pts, idx)])
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    with pytest.raises(ValueError):
        stacked.clearance(pts)  # a stacked world needs world_index
    with pytest.raises(ValueError):
        stacked.clearance(pts, world_index=np.full(m, len(worlds)))


# ------------------------------------------------------------------ the grid on a large field
def test_grid_large_field_matches_brute_force():
    rng = np.random.default_rng(99)
    n = 10_000
    centres = rng.uniform(0.0, 500.0, (n, 2))
    radii = rng.uniform(0.05, 1.5, n)
    shapes = [Circle(tuple(c), float(r)) for c, r in zip(centres, radii)]
    # long walls spanning many cells and a few polygons
    walls = [Segment((0.0, 250.0), (500.0, 260.0), 0.0), Segment((120.0, -20.0), (140.0, 480.0), 0.3)]
    polys = [Polygon.rectangle((300.0, 300.0), 40.0, 3.0, 0.4), Polygon.rectangle((50.0, 400.0), 2.0, 70.0, -0.2)]
    shapes += walls + polys
    pts = np.concatenate([rng.uniform(-50.0, 550.0, (300, 2)), centres[:50] + rng.normal(scale=0.5, size=(50, 2))])
    d = np.sqrt(((pts[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)) - radii[None, :]
    ref = d.min(axis=1)
    wall_space, _ = pymunk_space(walls + polys)
    ref = np.minimum(ref, pymunk_distances(wall_space, pts))
    for cell in (2.0, 5.0, 33.0):
        world = World(2, shapes, cell_size=cell)
        np.testing.assert_allclose(world.clearance(pts), ref, rtol=0, atol=1e-9)
        np.testing.assert_allclose(world.clearance(pts, max_distance=3.0), np.minimum(ref, 3.0), rtol=0, atol=1e-9)


def test_candidates_are_exactly_the_bounding_box_overlaps():
    rng = np.random.default_rng(8)
    shapes = random_field_2d(rng, n=300, size=100.0)
    world = World(2, shapes, cell_size=3.0)
    m = 200
    lo = rng.uniform(-20.0, 110.0, (m, 2))
    hi = lo + rng.uniform(0.0, 25.0, (m, 2))
    q, ids = world.candidates(np.zeros(m, dtype=np.int64), lo, hi)
    got = set(zip(q.tolist(), ids.tolist()))
    blo, bhi = world.box_lo, world.box_hi
    overlap = np.all((blo[None] <= hi[:, None]) & (bhi[None] >= lo[:, None]), axis=2)
    ref = set(zip(*map(lambda a: a.tolist(), np.nonzero(overlap))))
    assert got == ref
    # the boxes contain the shapes: every boundary sample lies in its shape's box
    from geo_reference import boundary_samples_2d

    # obstacle ids are the input order
    for k, s in enumerate(shapes):
        b = boundary_samples_2d(s, 0.2)
        assert np.all(b >= blo[k] - 1e-9) and np.all(b <= bhi[k] + 1e-9)
