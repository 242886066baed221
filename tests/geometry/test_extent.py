"""The extent cap MAX_EXTENT: at the cap the kernels agree with a 100-digit reference far below a
millimetre (and below the swept test's contact tolerance, so thin walls cannot tunnel); just
beyond it every obstacle parameter, region, query point, radius and range is refused by name."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import geo_extent_cases as G
import hiprec_reference as H
import radar_avoid_gym  # noqa: F401
from radar_avoid_gym.geometry import Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere, World
from radar_avoid_gym.geometry.cone3d import RANGE_TOL
from radar_avoid_gym.geometry.packed import MAX_EXTENT
from radar_avoid_gym.geometry.world import CONTACT_TOLERANCE, pack_shapes

BEYOND = float(np.nextafter(MAX_EXTENT, math.inf))
#: A tenth of the contact tolerance: a zero-thickness wall cannot slip through the swept test.
EXACT = CONTACT_TOLERANCE / 10.0


def _world(case: G.Case) -> World:
    return World(case.dim, [case.shape], ground=False if case.dim == 3 else None)


@pytest.mark.slow
@pytest.mark.parametrize("case", G.cases(MAX_EXTENT), ids=lambda c: c.name)
def test_at_the_cap_every_query_agrees_with_the_100_digit_reference(case):
    rng = np.random.default_rng(abs(hash(case.name)) % 2**32)
    world = _world(case)
    assert max(G.clearance_errors(case, world, rng)) <= EXACT
    assert max(G.swept_errors(case, world, rng)) <= EXACT  # includes: no crossing path is missed
    # closed forms and 2D: to rounding; the 3D iterative cone solver: within its stated RANGE_TOL
    assert max(G.scan_errors(case, world, rng)) <= RANGE_TOL + EXACT


def test_the_measurement_would_see_a_tunnel():
    """The same probes beyond the cap (lifted for the check) do find the failures the cap prevents."""
    import radar_avoid_gym.geometry.packed as packed

    saved = packed.MAX_EXTENT
    packed.MAX_EXTENT = 1e300
    try:
        case = next(c for c in G.cases(1e10) if c.name == "segment long r=0")
        errs = G.swept_errors(case, _world(case), np.random.default_rng(0), n=12)
    finally:
        packed.MAX_EXTENT = saved
    assert math.inf in errs  # a crossing path missed: the wall tunnels at 1e10 m


@pytest.mark.parametrize("dim", [2, 3])
def test_a_thin_wall_spanning_the_whole_extent_stops_the_vehicle(dim):
    """The report's case at the cap: a zero-thickness wall (2D) / 5 cm wire (3D) from -MAX_EXTENT to
    +MAX_EXTENT at y = 30 between (0, 0) and (50, 50): the flight ends in a collision at y = 30."""
    z = (5.0,) if dim == 3 else ()
    wall = (
        Segment((-MAX_EXTENT, 30.0), (MAX_EXTENT, 30.0), 0.0)
        if dim == 2
        else Capsule((-MAX_EXTENT + 1, 30.0, 5.0), (MAX_EXTENT - 1, 30.0, 5.0), 0.05)
    )
    world = World(dim, [wall], ground=False if dim == 3 else None)
    assert world.clearance([(25.0, 29.9) + z])[0] == pytest.approx(0.1 - (0.05 if dim == 3 else 0.0), abs=1e-9)
    env = gym.make(
        f"RadarAvoid{dim}D-v0", field=world, start=(0.0, 0.0) + z, goal=(50.0, 50.0) + z, disable_env_checker=True
    ).unwrapped
    env.reset(seed=0)
    for _ in range(2000):
        a = np.zeros(dim)
        a[:2] = 1.0 / math.sqrt(2.0)
        _, _, term, trunc, info = env.step(a)
        assert env.core.position[0, 1] <= 30.0 - (0.05 if dim == 3 else 0.0) + 1e-6  # never beyond the wall
        if term or trunc:
            break
    assert term and info["collision"]


def test_a_polygon_as_large_as_the_extent_keeps_clearance_and_contact():
    e = MAX_EXTENT
    poly = Polygon(((-e, 30.0), (e, 30.0), (e, e), (-e, e)))
    world = World(2, [poly])
    assert world.clearance([[25.0, 29.5]])[0] == pytest.approx(0.5, abs=1e-9)
    hit, frac = world.swept_collision([[25.0, 20.0]], [[25.0, 40.0]], 0.0)
    ref = H.swept(("polygon", poly.vertices), (25.0, 20.0), (25.0, 40.0), CONTACT_TOLERANCE)
    assert hit[0] and ref[0]
    assert abs(frac[0] - float(ref[1])) * 20.0 <= 1e-9  # the contact point to 1e-9 m


# ---------------------------------------------------------------------- just beyond the cap
PRIMITIVE_BEYOND = [
    (lambda b: Circle((b, 0.0), 1.0), r"Circle.center.*\[-1e\+07, 1e\+07\] m"),
    (lambda b: Circle((0.0, 0.0), b), r"Circle.radius.*\[0, 1e\+07\] m"),
    (lambda b: Segment((0.0, 0.0), (0.0, -b), 0.0), r"Segment.b.*\[-1e\+07, 1e\+07\] m"),
    (lambda b: Segment((0.0, 0.0), (1.0, 0.0), b), r"Segment.radius.*\[0, 1e\+07\] m"),
    (lambda b: Polygon(((0.0, 0.0), (b, 0.0), (0.0, 1.0))), r"Polygon.vertices.*\[-1e\+07, 1e\+07\] m"),
    (lambda b: Polygon.rectangle((0.0, 0.0), 2 * b, 1.0), r"rectangle width.*\(0, 1e\+07\] m"),
    (lambda b: Sphere((0.0, 0.0, b), 1.0), r"Sphere.center.*\[-1e\+07, 1e\+07\] m"),
    (lambda b: Sphere((0.0, 0.0, 0.0), b), r"Sphere.radius.*\[0, 1e\+07\] m"),
    (lambda b: Capsule((0.0, -b, 0.0), (0.0, 0.0, 0.0), 0.1), r"Capsule.a.*\[-1e\+07, 1e\+07\] m"),
    (lambda b: Capsule((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), b), r"Capsule.radius.*\[0, 1e\+07\] m"),
    (lambda b: Cylinder((0.0, b), 1.0), r"Cylinder.center.*\[-1e\+07, 1e\+07\] m"),
    (lambda b: Cylinder((0.0, 0.0), b), r"Cylinder.radius.*\[0, 1e\+07\] m"),
    (lambda b: Cylinder((0.0, 0.0), 1.0, 0.0, b), r"Cylinder.z_max.*\[-1e\+07, 1e\+07\] m"),
    (lambda b: Cylinder((0.0, 0.0), 1.0, -b, 0.0), r"Cylinder.z_min.*\[-1e\+07, 1e\+07\] m"),
    (lambda b: Box((b, 0.0, 0.0), (1.0, 1.0, 1.0)), r"Box.center.*\[-1e\+07, 1e\+07\] m"),
    (lambda b: Box((0.0, 0.0, 0.0), (1.0, b, 1.0)), r"Box.half_extents\[1\].*\(0, 1e\+07\] m"),
]


@pytest.mark.parametrize("make, match", PRIMITIVE_BEYOND)
def test_a_parameter_just_beyond_the_cap_is_refused_by_name(make, match):
    make(MAX_EXTENT * 0.5)  # well inside: fine
    with pytest.raises(ValueError, match=match):
        make(BEYOND)


# an obstacle whose coordinates and size are each within the cap, but not the two together
REACH_BEYOND = [
    (2, Circle((MAX_EXTENT - 1.0, 0.0), 2.0), r"shapes\[1\] \(Circle\) reaches x = 10000001\.0 m"),
    (2, Segment((0.0, MAX_EXTENT), (1.0, MAX_EXTENT), 0.5), r"shapes\[1\] \(Segment\) reaches y"),
    (3, Sphere((0.0, 0.0, -MAX_EXTENT + 1.0), 2.0), r"shapes\[1\] \(Sphere\) reaches z"),
    (3, Capsule((0.0, 0.0, 0.0), (0.0, 0.0, MAX_EXTENT), 0.1), r"shapes\[1\] \(Capsule\) reaches z"),
    (3, Cylinder((0.0, -MAX_EXTENT + 0.5), 1.0), r"shapes\[1\] \(Cylinder\) reaches y"),
    (3, Box((MAX_EXTENT - 1.0, 0.0, 0.0), (1.0, 1.0, 1.0), 0.5), r"shapes\[1\] \(Box\) reaches x"),
    (3, Box((0.0, 0.0, MAX_EXTENT - 0.5), (1.0, 1.0, 1.0)), r"shapes\[1\] \(Box\) reaches z"),
]


@pytest.mark.parametrize("dim, shape, match", REACH_BEYOND)
def test_an_obstacle_reaching_beyond_the_cap_is_refused_with_its_index(dim, shape, match):
    ok = Circle((0.0, 0.0), 1.0) if dim == 2 else Sphere((0.0, 0.0, 5.0), 1.0)
    with pytest.raises(ValueError, match=match + r".*\[-1e\+07, 1e\+07\] m.*MAX_EXTENT"):
        World(dim, [ok, shape], ground=False if dim == 3 else None)
    obs, poly = pack_shapes(dim, [ok, shape])
    with pytest.raises(ValueError, match=match.replace("shapes", "rows")):
        World.from_rows(dim, obs, poly, ground=False if dim == 3 else None)


@pytest.mark.parametrize("col, name", [(1, "center\\[0\\]"), (2, "center\\[1\\]"), (3, "radius")])
def test_packed_rows_beyond_the_cap_are_refused_by_parameter(col, name):
    obs, poly = pack_shapes(2, [Circle((0.0, 0.0), 1.0), Circle((1.0, 2.0), 0.5)])
    obs[1, col] = BEYOND
    with pytest.raises(ValueError, match=rf"rows\[1\] \(Circle\): {name} = 10000000\.000000002 must be"):
        World.from_rows(2, obs, poly)
    obs[1, col] = math.nan
    with pytest.raises(ValueError, match=rf"rows\[1\] \(Circle\): {name} = nan must be finite"):
        World.from_rows(2, obs, poly)


def test_a_polygon_row_beyond_the_cap_is_refused():
    obs, poly = pack_shapes(2, [Polygon(((0.0, 0.0), (1.0, 0.0), (0.0, 1.0)))])
    poly[0, 1, 0] = BEYOND
    with pytest.raises(ValueError, match=r"rows\[0\] \(Polygon\): vertices\[1\].*\[-1e\+07, 1e\+07\] m"):
        World.from_rows(2, obs, poly)


@pytest.mark.parametrize("dim", [2, 3])
def test_regions_queries_radii_and_ranges_beyond_the_cap_are_refused(dim):
    z = (5.0,) if dim == 3 else ()
    with pytest.raises(ValueError, match=r"region corners must lie in \[-1e\+07, 1e\+07\] m"):
        World(dim, [], region=((0.0, 0.0), (BEYOND, 1.0)))
    World(dim, [], region=((-MAX_EXTENT, -MAX_EXTENT), (MAX_EXTENT, MAX_EXTENT)))  # at the cap: fine
    w = World(
        dim,
        [Circle((0.0, 0.0), 1.0)] if dim == 2 else [Sphere((0.0, 0.0, 5.0), 1.0)],
        ground=False if dim == 3 else None,
    )
    edge = np.array([(MAX_EXTENT, -MAX_EXTENT) + z])
    assert w.clearance(edge)[0] > 0.9 * MAX_EXTENT
    for name, call in [
        ("points", lambda p: w.clearance(p)),
        ("start", lambda p: w.swept_collision(p, edge, 0.0)),
        ("end", lambda p: w.swept_collision(edge, p, 0.0)),
        ("positions", lambda p: w.radar_scan(p, np.eye(dim)[:1], 15.0, 0.3, 1)),
    ]:
        far = np.array([(BEYOND, 0.0) + z])
        with pytest.raises(ValueError, match=rf"{name} must be finite with every coordinate in \[-1e\+07, 1e\+07\] m"):
            call(far)
    with pytest.raises(ValueError, match=r"radius must be in \[0, 1e\+07\] m"):
        w.swept_collision(edge, edge, BEYOND)
    with pytest.raises(ValueError, match=r"max_range must be in \(0, 1e\+07\] m"):
        w.radar_scan(edge, np.eye(dim)[:1], BEYOND, 0.3, 1)
