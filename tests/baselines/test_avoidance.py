"""The building blocks of the laws against hand-computed values (radar_avoid_gym.baselines.avoidance)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radar_avoid_gym.baselines import avoidance as A
from radar_avoid_gym.dynamics import tracking_step


def test_k_avoid_hand_values():
    # k = min(1, exp(-|r0| + r_cr + r_avoid))
    r_cr = np.array([0.5, 0.5, 0.0, 1.5])
    r0 = np.array([5.0, 1.2, 1.0, 2.0])
    k = A.k_avoid(r0, r_cr, 1.0)
    assert k[0] == pytest.approx(math.exp(-3.5))  # 0.030197...
    assert k[1] == 1.0  # inside r_cr + r_avoid = 1.5
    assert k[2] == 1.0  # exactly at r_avoid
    assert k[3] == 1.0  # inside 2.5
    assert A.k_avoid(np.array([15.0]), np.array([1.5]), 1.0)[0] == pytest.approx(math.exp(-12.5))


def test_critical_range_hand_values():
    e0 = np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.6, 0.8]])
    v = np.array([[3.0, 0.0], [1.0, 1.0], [-2.0, 0.0], [3.0, 0.0]])
    r_cr = A.critical_range(v, e0, 3.0)
    assert r_cr[0] == pytest.approx(9.0 / 6.0)  # v^2 / (2 a_max) = 1.5 m
    assert r_cr[1] == pytest.approx(1.0 / 6.0)  # only the component along e0
    assert r_cr[2] == 0.0  # moving away: no stopping distance toward the obstacle
    assert r_cr[3] == pytest.approx(1.8**2 / 6.0)


def test_basic_modification_removes_component_along_e0():
    v_nom = np.array([[3.0, 0.0], [2.0, 2.0], [-3.0, 0.0]])
    e0 = np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    k = np.array([1.0, 0.5, 1.0])
    v_mod, active = A.basic_modification(v_nom, e0, k, np.array([True, True, True]))
    np.testing.assert_allclose(v_mod[0], [0.0, 0.0])
    np.testing.assert_allclose(v_mod[1], [1.0, 2.0])
    np.testing.assert_allclose(v_mod[2], [-3.0, 0.0])  # v_nom . e0 < 0: not applied
    assert active.tolist() == [True, True, False]
    v_mod, active = A.basic_modification(v_nom, e0, k, np.array([False, False, False]))
    np.testing.assert_allclose(v_mod, v_nom)


def test_rotation_sign_convention_positive_is_clockwise_right_turn():
    # the paper's matrix [[cos, sin], [-sin, cos]]
    g = math.radians(90)
    np.testing.assert_allclose(A.rotation_2d(g), [[0.0, 1.0], [-1.0, 0.0]], atol=1e-12)
    east = np.array([[1.0, 0.0]])
    north = np.array([[0.0, 1.0]])
    # heading east, a right (clockwise seen from above, z up) turn points south
    np.testing.assert_allclose(A.rotate_2d(east, g), [[0.0, -1.0]], atol=1e-12)
    # heading north, right is east
    np.testing.assert_allclose(A.rotate_2d(north, g), [[1.0, 0.0]], atol=1e-12)
    # clockwise: the cross product z . (e0 x e0_gamma) is negative
    r = A.rotate_2d(north, math.radians(30))[0]
    assert north[0, 0] * r[1] - north[0, 1] * r[0] < 0
    np.testing.assert_allclose(A.rotate_2d(north, g), north @ A.rotation_2d(g).T)


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@pytest.mark.parametrize("gamma_deg", [10.0, 40.0, 90.0, 135.0])
def test_eq13_unit_angle_and_largest_z(gamma_deg):
    rng = np.random.default_rng(3)
    e0 = _unit(rng.normal(size=(200, 3)))
    g = math.radians(gamma_deg)
    u = A.cone_direction_max_z(e0, g)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", u, e0), math.cos(g), atol=1e-12)
    # sample the whole cone around each e0 and check nothing has a larger z
    phi = np.linspace(0.0, 2 * np.pi, 721)
    for i in range(0, 200, 20):
        a = e0[i]
        p = _unit(np.cross(a, [0.3, -0.7, 0.2]))
        q = np.cross(a, p)
        cone = math.cos(g) * a + math.sin(g) * (np.cos(phi)[:, None] * p + np.sin(phi)[:, None] * q)
        assert u[i, 2] >= cone[:, 2].max() - 1e-9


def test_eq13_matches_the_printed_upper_sign_form():
    e0 = _unit(np.array([[0.3, -0.5, 0.4], [0.9, 0.1, -0.2]]))
    g = math.radians(40)
    s = np.sqrt(1 - e0[:, 2] ** 2)
    printed = np.stack(
        [
            (-e0[:, 0] * e0[:, 2] * math.sin(g) + e0[:, 0] * math.cos(g) * s) / s,
            (-e0[:, 1] * e0[:, 2] * math.sin(g) + e0[:, 1] * math.cos(g) * s) / s,
            s * math.sin(g) + e0[:, 2] * math.cos(g),
        ],
        axis=1,
    )
    np.testing.assert_allclose(A.cone_direction_max_z(e0, g), printed, atol=1e-12)


def test_eq13_vertical_axis_uses_the_reference():
    e0 = np.array([[0.0, 0.0, 1.0]])
    u = A.cone_direction_max_z(e0, math.radians(40), reference=np.array([[0.0, 2.0, 0.5]]))
    np.testing.assert_allclose(u[0], [0.0, math.sin(math.radians(40)), math.cos(math.radians(40))], atol=1e-12)


def test_perpendicular_is_horizontal_left_and_independent_of_gamma():
    rng = np.random.default_rng(5)
    e0 = _unit(rng.normal(size=(50, 3)))
    p40 = A.perpendicular_direction(e0, math.radians(40))
    p80 = A.perpendicular_direction(e0, math.radians(80))
    np.testing.assert_allclose(p40, p80, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(p40, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(p40[:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", p40, e0), 0.0, atol=1e-12)
    # ccw: left of e0 seen from above
    assert np.all(e0[:, 0] * p40[:, 1] - e0[:, 1] * p40[:, 0] > 0)
    np.testing.assert_allclose(A.perpendicular_direction(e0, math.radians(40), ccw=False), -p40)
    # eq. 15 literally
    u = A.cone_direction_max_z(e0, math.radians(40))
    c = np.cross(u, e0)
    np.testing.assert_allclose(p40, c / np.linalg.norm(c, axis=1, keepdims=True), atol=1e-12)


def test_random_unit_vectors():
    rng = np.random.default_rng(0)
    for dim, k in ((2, 1), (3, 2)):
        n = A.random_unit_vectors(rng.random((4000, k)), dim)
        np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
        assert np.all(np.abs(n.mean(axis=0)) < 0.05)  # no preferred direction


def test_brake_command_stops_within_the_critical_range_without_reversing():
    dt, a_max, tau_v, v_max = 0.05, 3.0, 0.5, 3.0
    x = np.zeros((1, 2))
    v = np.array([[3.0, 0.0]])
    r_cr = 9.0 / (2 * a_max)
    for _ in range(100):
        cmd = A.brake_command(v, a_max, tau_v, dt)
        x, v_new, acc = tracking_step(x, v, cmd, dt, v_max, a_max, tau_v)
        assert np.linalg.norm(acc) <= a_max + 1e-9
        assert v_new[0, 0] >= -1e-12  # never reverses
        v = v_new
    assert np.linalg.norm(v) < 1e-9
    assert x[0, 0] <= r_cr + 3.0 * dt  # the stopping distance (plus one step)


def test_bin_directions():
    axis = np.array([[0.0, 1.0]])
    np.testing.assert_allclose(A.bin_directions(axis, 1, math.radians(20))[0, 0], [0.0, 1.0])
    d = A.bin_directions(axis, 2, math.radians(20))[0]
    # bin 0 is the rightmost slice: heading north, right is +x
    assert d[0, 0] > 0 and d[1, 0] < 0
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    d3 = A.bin_directions(np.array([[1.0, 0.0, 0.0]]), 2, math.radians(20))[0]
    assert d3[0, 1] < 0 < d3[1, 1]  # heading east, right is -y


def test_cycle_speed_formula_values():
    from radar_avoid_gym.baselines.avoidance import cycle_angle, cycle_speed

    h = 0.1
    th = cycle_angle(h)
    assert np.tan(2 * th) == pytest.approx(np.sqrt(2 * h - h * h) / (1 - h))
    assert cycle_speed(0.05, 0.5, 3.0) == pytest.approx(0.1539, abs=1e-4)
    assert cycle_speed(0.03, 0.5) < 0.1 < cycle_speed(0.04, 0.5)  # below v_min for dt <= 0.03 s
    with pytest.raises(ValueError, match="h = dt / tau_v"):
        cycle_angle(1.5)


def test_period2_cycle_speed_at_dt_005_equals_the_formula():
    """The sampled loop of eqs. 6-8 (random law, a 0.25 m tree on the line to the goal, dt = 0.05 s)
    settles into the period-2 zig-zag: its speed matches v_max h sin(theta) / sqrt(2h - h^2) within 1 %."""
    from radar_avoid_gym.baselines.avoidance import cycle_speed
    from radar_avoid_gym.evaluation import evaluate
    from radar_avoid_gym.geometry.primitives import Circle
    from radar_avoid_gym.geometry.world import World

    world = World(2, [Circle((30.0, 0.15), 0.25)])
    (row,), (traj,) = evaluate(
        "random",
        "RadarAvoid2D-v0",
        {"field": world, "start": (0.0, 0.0), "goal": (100.0, 0.5), "dt": 0.05},
        seeds=[0],
        record=True,
    )
    speed = np.linalg.norm(traj.velocities, axis=1)
    cyc = speed[-30:-2]  # the last steps before the creep ends at the tree
    assert row.collision  # the creep: the cycle's mean velocity carries the vehicle into the tree
    assert np.mean(cyc) == pytest.approx(cycle_speed(0.05, 0.5, 3.0), rel=0.01)
    # period 2: the velocity direction alternates
    ang = np.arctan2(traj.velocities[-30:-2, 1], traj.velocities[-30:-2, 0])
    assert np.all(np.diff(np.sign(np.diff(ang))) != 0)
