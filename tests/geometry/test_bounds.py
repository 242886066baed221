"""Robust bounds: far fields and huge obstacles keep the grid bounded; nothing tunnels."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import radar_avoid_gym  # noqa: F401
from radar_avoid_gym.geometry import Capsule, Circle, Polygon, Segment, Sphere, World
from radar_avoid_gym.geometry.packed import MAX_EXTENT, MAX_GRID_SIDE


@pytest.mark.slow
def test_far_apart_obstacles_keep_the_grid_small_and_exact():
    w = World(2, [Circle((-1e5, -1e5), 1.0), Circle((1e5, 1e5), 1.0)])
    s = w.packed.slots[0]
    assert s[4] <= MAX_GRID_SIDE and s[5] <= MAX_GRID_SIDE and len(w.packed.cells) <= MAX_GRID_SIDE**2 + 1
    np.testing.assert_allclose(w.clearance([[1e5, 1e5 + 3.0], [-1e5 - 2.0, -1e5]]), [2.0, 1.0], atol=1e-9)
    r = w.radar_scan([[1e5 - 5.0, 1e5]], [[1.0, 0.0]], 15.0, np.radians(20.0), 1)
    assert r[0, 0] == pytest.approx(4.0, abs=1e-6)


@pytest.mark.slow
def test_a_huge_obstacle_is_solid_and_seen():
    """Obstacles as large as the extent cap allows keep the grid small and the queries exact."""
    r = MAX_EXTENT / 2
    w = World(2, [Circle((5.0, 5.0), r)])
    assert w.clearance([[0.0, 0.0]])[0] == pytest.approx(-(r - np.hypot(5.0, 5.0)), abs=1e-9)
    hit, frac = w.swept_collision([[5.0, 5.0 - 0.9 * MAX_EXTENT]], [[5.0, 5.0 - 0.1 * MAX_EXTENT]], 0.0)
    assert hit[0] and frac[0] == pytest.approx((0.9 - 0.5) / 0.8, abs=1e-12)
    w3 = World(3, [Sphere((0.0, 0.0, r), r - 10.0)], ground=False)
    assert w3.radar_scan([[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]], 15.0, 0.3, 1)[0, 0] == pytest.approx(10.0, abs=1e-9)


def test_beyond_the_supported_extent_is_a_clear_error():
    with pytest.raises(ValueError, match=r"Circle.radius.*\[0, 1e\+07\] m.*MAX_EXTENT"):
        World(2, [Circle((0.0, 0.0), 1e300)])


def test_an_endpoint_far_away_costs_nothing_in_memory():
    env = gym.make("RadarAvoid2D-v0", field="forest", start=(0.0, 0.0), goal=(3e4, 0.0), density=0.0)
    env.reset(seed=0)
    w = env.unwrapped.world
    assert len(w.packed.cells) <= MAX_GRID_SIDE**2 + 1


@pytest.mark.parametrize("dim", [2, 3])
def test_no_tunnelling_through_thin_walls_and_wires_at_high_speed(dim):
    """v_max 50 m/s and dt 0.2 s: 10 m per step across 0-thickness walls / 1 cm wires."""
    z = (5.0,) if dim == 3 else ()
    wall = (
        Segment((20.0, -50.0), (20.0, 50.0), 0.0) if dim == 2 else Capsule((20.0, -50.0, 5.0), (20.0, 50.0, 5.0), 0.01)
    )
    world = World(dim, [wall])
    env = gym.make(
        f"RadarAvoid{dim}D-v0",
        field=world,
        start=(0.0, 0.0) + z,
        goal=(60.0, 0.0) + z,
        v_max=50.0,
        a_max=100.0,
        dt=0.2,
        tau_v=0.001,
        disable_env_checker=True,
    ).unwrapped
    for seed in range(5):
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        for _ in range(40):
            a = np.zeros(dim)
            a[0] = 1.0
            a[1] = rng.uniform(-0.2, 0.2)
            _, _, term, trunc, info = env.step(a)
            assert env.core.position[0, 0] <= 20.0 + 1e-6  # never beyond the wall
            if term:
                assert info["collision"]
                break
        assert term


def test_extreme_dt_and_tau_stay_finite():
    for kw in ({"dt": 1e-4, "tau_v": 10.0}, {"dt": 0.2, "tau_v": 1e-3, "a_max": 100.0}, {"dt": 1e-4, "tau_v": 1e-3}):
        env = gym.make("RadarAvoid2D-v0", field="forest", disable_env_checker=True, **kw).unwrapped
        env.reset(seed=0)
        for a in (np.array([1e300, -1e300]), np.array([1.0, 0.0]), np.array([-1e-300, 0.0])):
            obs, r, *_ = env.step(a)
            assert np.all(np.isfinite(obs)) and np.isfinite(r)
            assert np.linalg.norm(env.core.velocity[0]) <= env.config.vehicle.v_max * (1 + 1e-12)


def test_point_obstacles_semantics():
    w = World(2, [Circle((10.0, 0.0), 0.0)])
    assert w.clearance([[7.0, 4.0]])[0] == pytest.approx(5.0)
    # the swept path of a disc of radius 0.5 passes 0.4 m from the point: contact
    hit, frac = w.swept_collision([[0.0, 0.4]], [[20.0, 0.4]], 0.5)
    assert hit[0] and frac[0] == pytest.approx((10.0 - np.sqrt(0.25 - 0.16)) / 20.0, abs=1e-6)
    hit, _ = w.swept_collision([[0.0, 0.6]], [[20.0, 0.6]], 0.5)
    assert not hit[0]
    # seen when inside the sector, at its distance; not when outside
    assert w.radar_scan([[0.0, 0.0]], [[1.0, 0.0]], 15.0, np.radians(20.0), 1)[0, 0] == pytest.approx(10.0)
    assert w.radar_scan([[0.0, 0.0]], [[0.0, 1.0]], 15.0, np.radians(20.0), 1)[0, 0] == 15.0
    w3 = World(3, [Sphere((10.0, 0.0, 5.0), 0.0)], ground=False)
    assert w3.radar_scan([[0.0, 0.0, 5.0]], [[1.0, 0.0, 0.0]], 15.0, np.radians(20.0), 1)[0, 0] == pytest.approx(
        10.0, abs=1e-3
    )
    assert Polygon.rectangle((0, 0), 1, 1) is not None
