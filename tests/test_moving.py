"""The public moving-obstacle API (radar_avoid_gym.moving): validation, equality, pickling, packing."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

from radar_avoid_gym.geometry import moving as MV
from radar_avoid_gym.geometry.packed import MAX_EXTENT
from radar_avoid_gym.geometry.primitives import Box, Capsule, Circle, Cylinder, Polygon, Segment, Sphere
from radar_avoid_gym.geometry.world import pack_shapes
from radar_avoid_gym.moving import (
    MAX_MOVING,
    MAX_SPEED,
    MAX_TURN_RATE,
    MAX_WAYPOINTS,
    Linear,
    MovingField,
    MovingObstacle,
    MovingSet,
    Patrol,
    RandomWalk,
)

C2 = MovingObstacle(Circle((1.0, 2.0), 0.5), Linear((1.0, 0.0)))
S3 = MovingObstacle(Sphere((1.0, 2.0, 3.0), 0.5), Linear((1.0, 0.0, 0.0)))
B2 = [[-10.0, -10.0], [10.0, 10.0]]
B3 = [[-10.0, -10.0, 0.0], [10.0, 10.0, 10.0]]

BAD = {
    # motion models
    "Linear.velocity": [
        lambda: Linear((math.nan, 0.0)),
        lambda: Linear((0.0, math.inf)),
        lambda: Linear((0.0, 0.0, -math.inf)),
        lambda: Linear((MAX_SPEED * 0.8, MAX_SPEED * 0.8)),  # each component allowed, the speed not
        lambda: Linear((MAX_SPEED + 1.0, 0.0)),
        lambda: Linear((1.0, 0.0, 0.0, 0.0)),
        lambda: Linear((1.0,)),
        lambda: Linear("ab"),
        lambda: Linear((True, False)),
        lambda: Linear(None),
    ],
    "Linear.edge": [
        lambda: Linear((1.0, 0.0), edge="stick"),
        lambda: Linear((1.0, 0.0), edge=None),
        lambda: Linear((1.0, 0.0), edge="Bounce"),
    ],
    "Patrol.waypoints": [
        lambda: Patrol((), 1.0),
        lambda: Patrol(tuple((float(i), 0.0) for i in range(MAX_WAYPOINTS + 1)), 1.0),
        lambda: Patrol(((0.0, 0.0), (1.0, 1.0, 1.0)), 1.0),  # mixed dimensions
        lambda: Patrol(((0.0, 0.0, 0.0, 0.0),), 1.0),
        lambda: Patrol(((math.nan, 0.0),), 1.0),
        lambda: Patrol(((2.0 * MAX_EXTENT, 0.0),), 1.0),
        lambda: Patrol(5, 1.0),
    ],
    "Patrol.speed": [
        lambda: Patrol(((0.0, 0.0),), 0.0),
        lambda: Patrol(((0.0, 0.0),), -1.0),
        lambda: Patrol(((0.0, 0.0),), MAX_SPEED + 1.0),
        lambda: Patrol(((0.0, 0.0),), math.nan),
        lambda: Patrol(((0.0, 0.0),), "1"),
        lambda: Patrol(((0.0, 0.0),), True),
    ],
    "RandomWalk.speed": [
        lambda: RandomWalk((3.0, 1.0)),
        lambda: RandomWalk((-1.0, 1.0)),
        lambda: RandomWalk((1.0, MAX_SPEED + 1.0)),
        lambda: RandomWalk((1.0, math.nan)),
        lambda: RandomWalk(1.0),
        lambda: RandomWalk((1.0, 2.0, 3.0)),
    ],
    "RandomWalk.turn_rate": [
        lambda: RandomWalk(turn_rate=-0.1),
        lambda: RandomWalk(turn_rate=MAX_TURN_RATE + 1.0),
        lambda: RandomWalk(turn_rate=math.inf),
    ],
    "RandomWalk.heading": [lambda: RandomWalk(heading=math.nan)],
    "RandomWalk.pitch": [lambda: RandomWalk(pitch=MV.MAX_PITCH + 0.01), lambda: RandomWalk(pitch=-1.0)],
    # obstacles
    "shape": [
        lambda: MovingObstacle(Polygon(((0.0, 0.0), (1.0, 0.0), (0.0, 1.0))), Linear((1.0, 0.0))),
        lambda: MovingObstacle(Box((0.0, 0.0, 1.0), (1.0, 1.0, 1.0)), Linear((1.0, 0.0, 0.0))),
        lambda: MovingObstacle(Cylinder((0.0, 0.0), 1.0), Linear((1.0, 0.0, 0.0))),
        lambda: MovingObstacle("circle", Linear((1.0, 0.0))),
    ],
    "motion": [
        lambda: MovingObstacle(Circle((0.0, 0.0), 1.0), Linear((1.0, 0.0, 0.0))),
        lambda: MovingObstacle(Segment((0.0, 0.0), (1.0, 0.0)), Patrol(((1.0, 1.0, 1.0),), 1.0)),
        lambda: MovingObstacle(Sphere((0.0, 0.0, 1.0), 1.0), Linear((1.0, 0.0))),
        lambda: MovingObstacle(Capsule((0.0, 0.0, 1.0), (1.0, 0.0, 1.0)), Patrol(((1.0, 1.0),), 1.0)),
        lambda: MovingObstacle(Circle((0.0, 0.0), 1.0), "fast"),
        lambda: MovingObstacle(Circle((0.0, 0.0), 1.0), None),
    ],
    # sets
    "dimension": [
        lambda: MovingSet((C2, S3), B2),
        lambda: MovingSet((C2,), B3),
        lambda: MovingSet((S3,), B2),
    ],
    "bounds": [
        lambda: MovingSet((C2,), [[0.0, 0.0], [10.0, 0.0]]),  # lo == hi
        lambda: MovingSet((C2,), [[5.0, 0.0], [1.0, 10.0]]),  # lo > hi
        lambda: MovingSet((C2,), [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]),
        lambda: MovingSet((C2,), np.zeros((2, 4))),
        lambda: MovingSet((C2,), [0.0, 1.0]),
        lambda: MovingSet((C2,), [[math.nan, 0.0], [1.0, 1.0]]),
        lambda: MovingSet((C2,), [[-math.inf, 0.0], [1.0, 1.0]]),
        lambda: MovingSet((C2,), [[-2.0 * MAX_EXTENT, 0.0], [1.0, 1.0]]),
        lambda: MovingSet((C2,), "ab"),
        lambda: MovingSet((C2,), None),
        lambda: MovingSet((C2,), [[False, False], [True, True]]),
        lambda: MovingField("empty", (C2,), bounds=[[0.0, 0.0], [0.0, 0.0]]),
    ],
    "obstacles": [
        lambda: MovingSet((C2,) * (MAX_MOVING + 1), B2),
        lambda: MovingSet((C2, "x"), B2),
        lambda: MovingField("empty", (C2,) * (MAX_MOVING + 1)),
        lambda: MovingField("empty", (C2, 1)),
    ],
    "3D": [lambda: MovingField("empty", (C2,)).moving_set(3, None)],
}


@pytest.mark.parametrize(
    "name,make",
    [(n, m) for n, ms in BAD.items() for m in ms],
    ids=[f"{n}-{i}" for n, ms in BAD.items() for i in range(len(ms))],
)
def test_bad_input_raises_value_error_naming_it(name, make):
    with pytest.raises(ValueError) as err:
        make()
    assert name.lower() in str(err.value).lower(), str(err.value)


def test_limits_are_inclusive():
    assert len(MovingSet((C2,) * MAX_MOVING, B2)) == MAX_MOVING
    assert len(Patrol(tuple((float(i), 0.0) for i in range(MAX_WAYPOINTS)), MAX_SPEED).waypoints) == MAX_WAYPOINTS
    s = MAX_SPEED / math.sqrt(2.0) * (1.0 - 1e-12)
    assert Linear((s, s)).velocity == (s, s)
    assert RandomWalk((0.0, MAX_SPEED), MAX_TURN_RATE, pitch=MV.MAX_PITCH).speed == (0.0, MAX_SPEED)
    assert RandomWalk((2.0, 2.0)).speed == (2.0, 2.0)  # lo == hi: a constant speed
    assert len(MovingSet((), B3)) == 0 and MovingSet((), B3).dim == 3


def test_values_are_normalised():
    assert Linear(np.array([1, 2])).velocity == (1.0, 2.0)
    assert all(type(v) is float for v in Linear([1, 2, 3]).velocity)
    p = Patrol([np.array([1, 2]), [3.0, 4.0]], 2)
    assert p.waypoints == ((1.0, 2.0), (3.0, 4.0)) and p.speed == 2.0
    assert RandomWalk([1, 2]).speed == (1.0, 2.0)
    ms = MovingSet([C2], np.array(B2))
    assert isinstance(ms.obstacles, tuple) and ms.bounds.dtype == np.float64
    assert not ms.bounds.flags.writeable
    assert ms.shapes == (C2.shape,) and ms.dim == 2 and C2.dim == 2 and S3.dim == 3


# ---------------------------------------------------------------------- equality and pickling
def _a_set() -> MovingSet:
    obs = (
        MovingObstacle(Circle((1.0, 2.0), 0.5), Linear((1.0, -0.5), edge="wrap")),
        MovingObstacle(Segment((0.0, 0.0), (2.0, 1.0), 0.2), Patrol(((5.0, 5.0), (-5.0, 5.0)), 1.5)),
        MovingObstacle(Circle((-3.0, 4.0), 0.3), RandomWalk((0.5, 1.5), 0.7, 1.0)),
    )
    return MovingSet(obs, B2)


def test_moving_set_equality():
    a, b = _a_set(), _a_set()
    assert a == b and not (a != b)
    assert a == MovingSet(list(a.obstacles), np.array(B2, dtype=np.float32))
    assert a != MovingSet(a.obstacles, [[-10.0, -10.0], [10.0, 11.0]])
    assert a != MovingSet(a.obstacles[:2], B2)
    assert a != MovingSet(a.obstacles[::-1], B2)
    other = MovingObstacle(Circle((1.0, 2.0), 0.5), Linear((1.0, -0.5), edge="bounce"))
    assert a != MovingSet((other,) + a.obstacles[1:], B2)
    assert a != "a set" and a != None  # noqa: E711
    with pytest.raises(TypeError):
        hash(a)


@pytest.mark.parametrize("clone", [lambda x: pickle.loads(pickle.dumps(x)), copy.deepcopy], ids=["pickle", "deepcopy"])
def test_round_trips_are_equal(clone):
    a = _a_set()
    b = clone(a)
    assert b == a and b is not a
    assert b.obstacles == a.obstacles
    np.testing.assert_array_equal(b.bounds, a.bounds)
    for o in a.obstacles:
        assert clone(o) == o and clone(o.motion) == o.motion
    pa, pb = a.pack(), b.pack()
    for f in ("local", "ref", "vel", "prm", "waypoints", "bounds"):
        np.testing.assert_array_equal(getattr(pa, f), getattr(pb, f))
    field = MovingField("forest", a.obstacles, bounds=B2)
    f2 = clone(field)
    assert f2 == field and f2.moving_set(2, None) == a


@pytest.mark.parametrize("clone", [lambda x: pickle.loads(pickle.dumps(x)), copy.deepcopy], ids=["pickle", "deepcopy"])
def test_round_trip_keeps_bounds_read_only(clone):
    """A MovingSet's bounds are read-only (set in __post_init__); a copy keeps them so, as a
    Field's arrays do (Field.__setstate__)."""
    b = clone(_a_set())
    assert not b.bounds.flags.writeable


# ---------------------------------------------------------------------- packing
def _random_shapes(rng, dim, n):
    out = []
    for _ in range(n):
        c = rng.uniform(-50.0, 50.0, dim)
        r = float(rng.uniform(0.0, 2.0))
        if rng.random() < 0.5:
            out.append(Circle(tuple(c), r) if dim == 2 else Sphere(tuple(c), r))
        else:
            h = rng.normal(size=dim) * 2.0
            a, b = tuple(c - h), tuple(c + h)
            out.append(Segment(a, b, r) if dim == 2 else Capsule(a, b, r))
    return out


def _translated(shape, off):
    if isinstance(shape, (Circle, Sphere)):
        return type(shape)(tuple(np.array(shape.center) + off), shape.radius)
    return type(shape)(tuple(np.array(shape.a) + off), tuple(np.array(shape.b) + off), shape.radius)


@pytest.mark.parametrize("dim", [2, 3])
def test_packed_poses_are_the_shapes_translated(dim):
    rng = np.random.default_rng(dim)
    shapes = _random_shapes(rng, dim, 40)
    lim = [[-100.0] * dim, [100.0] * dim]
    ms = MovingSet(tuple(MovingObstacle(s, Linear(tuple([0.5] * dim))) for s in shapes), lim)
    packed = ms.pack()
    assert len(packed) == 40 and packed.dim == dim
    # the reference point: a circle's or sphere's centre, a segment's or capsule's midpoint
    for s, r in zip(shapes, packed.ref):
        ref = np.array(s.center) if isinstance(s, (Circle, Sphere)) else (np.array(s.a) + np.array(s.b)) / 2
        np.testing.assert_allclose(r[:dim], ref, rtol=0, atol=1e-12)
        assert np.all(r[dim:] == 0.0)
    rows, _ = pack_shapes(dim, shapes)
    np.testing.assert_allclose(packed.poses(packed.ref), rows, rtol=0, atol=1e-12)
    off = rng.uniform(-30.0, 30.0, (40, dim))
    ref = packed.ref.copy()
    ref[:, :dim] += off
    moved, _ = pack_shapes(dim, [_translated(s, o) for s, o in zip(shapes, off)])
    np.testing.assert_allclose(packed.poses(ref), moved, rtol=0, atol=1e-12)
    assert not np.allclose(packed.poses(ref), rows)


def test_packed_motion_parameters():
    a = _a_set()
    p = a.pack()
    assert p.prm[:, MV.MV_MODEL].tolist() == [MV.CONSTANT_WRAP, MV.PATROL, MV.WANDER]
    np.testing.assert_array_equal(p.vel[0], [1.0, -0.5, 0.0])
    assert (p.prm[1, MV.MV_WP_BASE], p.prm[1, MV.MV_WP_COUNT], p.prm[1, MV.MV_SPEED]) == (0.0, 2.0, 1.5)
    np.testing.assert_array_equal(p.waypoints, [[5.0, 5.0, 0.0], [-5.0, 5.0, 0.0]])
    # a random walk starts at the middle of its speed range, along its heading
    np.testing.assert_allclose(p.vel[2, :2], [math.cos(1.0), math.sin(1.0)], rtol=1e-15)
    assert (p.prm[2, MV.MV_SPEED_LO], p.prm[2, MV.MV_SPEED_HI], p.prm[2, MV.MV_TURN]) == (0.5, 1.5, 0.7)
    walk3 = MovingSet((MovingObstacle(Sphere((0.0, 0.0, 5.0), 1.0), RandomWalk((1.0, 3.0), 1.0, 0.5, -0.2)),), B3)
    v = walk3.pack().vel[0]
    np.testing.assert_allclose(
        v, 2.0 * np.array([math.cos(-0.2) * math.cos(0.5), math.cos(-0.2) * math.sin(0.5), math.sin(-0.2)]), rtol=1e-14
    )
    # a second patrol's waypoints follow the first's in the table
    two = MovingSet((a.obstacles[1], a.obstacles[1]), B2).pack()
    assert two.prm[:, MV.MV_WP_BASE].tolist() == [0.0, 2.0] and len(two.waypoints) == 4


def test_moving_field_default_bounds_hold_the_start_poses_and_waypoints():
    far = MovingObstacle(Circle((200.0, -80.0), 1.0), Patrol(((300.0, 10.0), (-40.0, -200.0)), 2.0))
    ms = MovingField("empty", (C2, far)).moving_set(2, np.array([[0.0, 0.0], [50.0, 20.0]]))
    lo, hi = ms.bounds
    for p in ((1.0, 2.0), (200.0, -80.0), (300.0, 10.0), (-40.0, -200.0), (0.0, 0.0), (50.0, 20.0)):
        assert np.all(lo <= p) and np.all(np.array(p) <= hi), p
    given = MovingField("empty", (C2,), bounds=B2).moving_set(2, np.array([[0.0, 0.0], [50.0, 20.0]]))
    np.testing.assert_array_equal(given.bounds, B2)
    s3 = MovingField("empty", (S3,)).moving_set(3, None)
    assert s3.bounds[0, 2] >= 0.0  # not below the ground


@pytest.mark.parametrize(
    "shape", [Circle((MAX_EXTENT - 1e3, 0.0), 1e5), Segment((0.0, MAX_EXTENT - 10.0), (0.0, MAX_EXTENT - 20.0), 50.0)]
)
def test_a_shape_beyond_the_extent_is_refused(shape):
    """MovingSet checks at construction that every shape lies within the geometry's extent (as a
    World does for static shapes: the shape's coordinates plus its size)."""
    with pytest.raises(ValueError, match="MAX_EXTENT|extent"):
        MovingSet((MovingObstacle(shape, Linear((1.0, 0.0))),), B2)
