"""Moving obstacles of the generators: the crossing and patrol fields and the ``moving=K`` walkers."""

from __future__ import annotations

import numpy as np
import pytest

from radar_avoid_gym.envs.dynamic import DynamicTable
from radar_avoid_gym.fields import FIELD_DIMS, generate_field
from radar_avoid_gym.fields.movers import keep_out
from radar_avoid_gym.geometry import moving as MV
from radar_avoid_gym.geometry.primitives import Circle, Sphere
from radar_avoid_gym.moving import Linear, MovingSet, Patrol, RandomWalk

VR = 0.3  # vehicle radius of these calls (m)
ROUTES = {2: [None, ((0.0, 0.0), (50.0, 30.0))], 3: [None, ((0.0, 0.0, 4.0), (-40.0, 60.0, 9.0))]}


def rng(seed=0):
    return np.random.default_rng(seed)


def _gen(name, dim, seed=0, route=None, **opt):
    start, goal = route if route is not None else (None, None)
    return generate_field(name, dim, rng(seed), start=start, goal=goal, vehicle_radius=VR, **opt)


def _frame(f):
    d = f.goal[:2] - f.start[:2]
    length = float(np.linalg.norm(d))
    u = d / length
    return u, np.array([-u[1], u[0]]), length


def _ref(shape):
    return np.array(shape.center)


def _stations(f, k):
    return np.linspace(0.15, 0.85, k) * _frame(f)[2]


@pytest.mark.parametrize("name", ["crossing", "patrol"])
@pytest.mark.parametrize("dim", [2, 3])
def test_seeded_determinism(name, dim):
    a, b, c = _gen(name, dim, 3), _gen(name, dim, 3), _gen(name, dim, 4)
    assert a == b and a.moving == b.moving and a.moving is not b.moving
    assert a.moving != c.moving
    assert len(a.moving) == {"crossing": 12, "patrol": 6}[name]
    assert a.moving.dim == dim
    with_trees = _gen(name, dim, 3, trees=0.01)
    assert len(with_trees.shapes) > 0 and with_trees == _gen(name, dim, 3, trees=0.01)


@pytest.mark.parametrize("name", ["crossing", "patrol"])
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("route", [0, 1])
def test_moving_obstacles_start_clear_of_the_endpoints(name, dim, route):
    for seed in range(6):
        f = _gen(name, dim, seed, ROUTES[dim][route], radius=1.2, count=20)
        for o in f.moving.obstacles:
            gap = keep_out(f, o.shape.radius, VR)
            assert gap == o.shape.radius + VR + 1.5 + 2.0
            p = _ref(o.shape)
            assert np.linalg.norm(p - f.start) >= gap and np.linalg.norm(p - f.goal) >= gap, (seed, p)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("route", [0, 1])
def test_crossing_velocities_are_perpendicular_to_the_route(dim, route):
    f = _gen("crossing", dim, 5, ROUTES[dim][route], count=9, speed=(1.5, 4.0), half_width=15.0, radius=0.6)
    u, n, length = _frame(f)
    along = _stations(f, 9)
    signs = set()
    for i, o in enumerate(f.moving.obstacles):
        assert isinstance(o.motion, Linear) and o.motion.edge == "wrap"
        assert isinstance(o.shape, Circle if dim == 2 else Sphere) and o.shape.radius == 0.6
        v = np.array(o.motion.velocity)
        assert abs(float(v[:2] @ u)) <= 1e-12 * np.linalg.norm(v)
        assert 1.5 <= np.linalg.norm(v) <= 4.0
        if dim == 3:
            assert v[2] == 0.0
        signs.add(np.sign(v[:2] @ n))
        p = _ref(o.shape)[:2] - f.start[:2]
        assert abs(p @ u - along[i]) < 1e-9  # on the crossing line of its station
        assert abs(p @ n) <= 15.0 + 1e-9  # inside the band
        if dim == 3:
            z_route = f.start[2] + (f.goal[2] - f.start[2]) * along[i] / length
            assert abs(o.shape.center[2] - max(z_route, 0.7)) <= 1.0 + 1e-9
    assert signs == {-1.0, 1.0}  # both directions occur


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("route", [0, 1])
def test_patrol_waypoints_are_either_side_of_the_route(dim, route):
    f = _gen("patrol", dim, 2, ROUTES[dim][route], count=7, half_width=9.0, speed=(0.5, 3.0))
    u, n, length = _frame(f)
    along = _stations(f, 7)
    for i, o in enumerate(f.moving.obstacles):
        assert isinstance(o.motion, Patrol) and len(o.motion.waypoints) == 2
        assert 0.5 <= o.motion.speed <= 3.0
        w = np.array(o.motion.waypoints) - f.start
        side = w[:, :2] @ n
        assert side[0] * side[1] < 0 and np.allclose(np.abs(side), 9.0)  # one each side, at the band's edges
        np.testing.assert_allclose(w[:, :2] @ u, along[i], atol=1e-9)
        p = _ref(o.shape) - f.start
        assert abs(p[:2] @ u - along[i]) < 1e-9 and abs(p[:2] @ n) <= 9.0 + 1e-9  # on the beat
        if dim == 3:
            z = f.start[2] + (f.goal[2] - f.start[2]) * along[i] / length
            np.testing.assert_allclose(w[:, 2] + f.start[2], z)
            assert o.shape.center[2] == pytest.approx(z)


@pytest.mark.parametrize("name", sorted(FIELD_DIMS))
def test_moving_k_adds_random_walkers(name):
    for dim in sorted(FIELD_DIMS[name]):
        base = _gen(name, dim, 1)
        f = _gen(name, dim, 1, moving=5, moving_speed=(0.7, 1.9), moving_radius=0.8, moving_turn_rate=0.4)
        old = () if base.moving is None else base.moving.obstacles
        assert f.moving.obstacles[: len(old)] == old
        walkers = f.moving.obstacles[len(old) :]
        assert len(walkers) == 5
        for o in walkers:
            assert isinstance(o.motion, RandomWalk)
            assert o.motion.speed == (0.7, 1.9) and o.motion.turn_rate == 0.4
            assert isinstance(o.shape, Circle if dim == 2 else Sphere) and o.shape.radius == 0.8
            p = _ref(o.shape)
            gap = keep_out(f, 0.8, VR)
            assert np.linalg.norm(p - f.start) >= gap and np.linalg.norm(p - f.goal) >= gap
            assert np.all(p >= f.moving.bounds[0]) and np.all(p <= f.moving.bounds[1])
            if dim == 3:
                assert p[2] >= 1.0 + 0.8
        # the static field is that of the same seed without walkers
        assert f.shapes == base.shapes
        assert np.array_equal(f.start, base.start) and np.array_equal(f.goal, base.goal)
        assert f == _gen(name, dim, 1, moving=5, moving_speed=(0.7, 1.9), moving_radius=0.8, moving_turn_rate=0.4)


def test_forest_moving_5():
    f = generate_field("forest", 2, rng(0), moving=5)
    assert isinstance(f.moving, MovingSet) and len(f.moving) == 5
    assert all(isinstance(o.motion, RandomWalk) for o in f.moving.obstacles)
    assert all(o.motion.speed == (0.5, 2.0) and o.shape.radius == 0.5 for o in f.moving.obstacles)
    headings = [o.motion.heading for o in f.moving.obstacles]
    assert len(set(headings)) == 5
    assert generate_field("forest", 2, rng(0)).moving is None
    assert generate_field("forest", 2, rng(0), moving=0).moving is None


@pytest.mark.parametrize(
    "bad,option",
    [
        (dict(moving=-1), "moving"),
        (dict(moving=2.5), "moving"),
        (dict(moving=True), "moving"),
        (dict(moving=1025), "moving"),
        (dict(moving_speed=(3, 1)), "moving_speed"),
        (dict(moving_speed=5.0), "moving_speed"),
        (dict(moving_speed=(0.5, 500.0)), "moving_speed"),
        (dict(moving_radius=0), "moving_radius"),
        (dict(moving_radius=11.0), "moving_radius"),
        (dict(moving_turn_rate=-1.0), "moving_turn_rate"),
        (dict(moving_turn_rate=float("nan")), "moving_turn_rate"),
    ],
)
@pytest.mark.parametrize("name", ["forest", "crossing"])
def test_bad_moving_options_name_the_option(bad, option, name):
    with pytest.raises(ValueError, match=option):
        generate_field(name, 2, rng(), **bad)


@pytest.mark.parametrize(
    "bad,option",
    [
        (dict(speed=(3.0, 1.0)), "speed"),
        (dict(count=0), "count"),
        (dict(radius=0.0), "radius"),
        (dict(half_width=1.0), "half_width"),
    ],
)
@pytest.mark.parametrize("name", ["crossing", "patrol"])
def test_bad_generator_options(bad, option, name):
    with pytest.raises(ValueError, match=option):
        generate_field(name, 3, rng(), **bad)


def test_crossing_and_walkers_share_one_set():
    f = _gen("crossing", 2, 0, moving=3)
    assert len(f.moving) == 15
    assert [type(o.motion) for o in f.moving.obstacles] == [Linear] * 12 + [RandomWalk] * 3
    plain = _gen("crossing", 2, 0)
    assert np.all(f.moving.bounds[0] <= plain.moving.bounds[0]) and np.all(f.moving.bounds[1] >= plain.moving.bounds[1])


@pytest.mark.parametrize("route", [0, 1])
def test_crossing_obstacles_keep_to_their_crossing_lines(route):
    """The docstring: obstacles cross the route at their stations and wrap at the edges of the
    band, so each stays on its crossing line (and away from the endpoints) for ever."""
    f = _gen("crossing", 2, 0, ROUTES[2][route])
    u, n, _ = _frame(f)
    t = DynamicTable(1, 2)
    t.install(0, f.moving, None)
    d = t.arrays()
    m = len(f.moving)
    along0 = (d.ref[:m, :2] - f.start) @ u
    drift, near = 0.0, np.inf
    for _ in range(3000):
        MV.advance_group(d, 0, 2, 0.1)
        drift = max(drift, float(np.abs((d.ref[:m, :2] - f.start) @ u - along0).max()))
        near = min(
            near,
            float(np.linalg.norm(d.ref[:m, :2] - f.start, axis=1).min()),
            float(np.linalg.norm(d.ref[:m, :2] - f.goal, axis=1).min()),
        )
    assert drift < 1e-6, drift
    assert near >= keep_out(f, 0.75, VR), near
