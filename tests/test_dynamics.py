"""The limited double integrator and the nominal tracking law: closed forms, references, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radar_avoid_gym.dynamics import (
    acceleration_command,
    integrate,
    nominal_command,
    saturate_norm,
    tracking_step,
)

V_MAX, A_MAX, TAU_V, TAU_X = 3.0, 3.0, 0.5, 0.25


def norms(u):
    return np.linalg.norm(u, axis=-1)


# ------------------------------------------------------------------ closed forms
@pytest.mark.parametrize("dim", [2, 3])
def test_constant_acceleration_from_rest_is_exact(dim):
    rng = np.random.default_rng(dim)
    b = 64
    a = rng.normal(size=(b, dim))
    a *= rng.uniform(0.1, 2.0, (b, 1)) / norms(a)[:, None]
    x0 = rng.uniform(-50.0, 50.0, (b, dim))
    for dt in (0.01, 0.05, 0.2):
        n = int(round(1.0 / dt))  # |a| t <= 2 m/s < v_max: no saturation
        x, v = x0.copy(), np.zeros((b, dim))
        for k in range(1, n + 1):
            x, v = integrate(x, v, a, dt, V_MAX)
            t = k * dt
            np.testing.assert_allclose(v, a * t, rtol=1e-12, atol=1e-13)
            np.testing.assert_allclose(x, x0 + a * t * t / 2, rtol=1e-12, atol=1e-11)


def test_constant_acceleration_with_initial_velocity_is_exact():
    rng = np.random.default_rng(1)
    b = 32
    v0 = rng.normal(size=(b, 3))
    v0 *= 1.0 / norms(v0)[:, None]
    a = rng.normal(size=(b, 3))
    a *= 0.9 / norms(a)[:, None]  # |v0 + a t| <= 1 + 0.9 * 2 < v_max for t <= 2 s
    x, v = np.zeros((b, 3)), v0.copy()
    dt = 0.1
    for k in range(1, 21):
        x, v = integrate(x, v, a, dt, V_MAX)
        t = k * dt
        np.testing.assert_allclose(v, v0 + a * t, rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(x, v0 * t + a * t * t / 2, rtol=1e-12, atol=1e-12)


def _straight_flight(distance: float, dt: float, t_end: float, direction: np.ndarray):
    """The nominal closed loop from rest toward a goal ``distance`` m along ``direction``."""
    d = len(direction)
    x, v = np.zeros((1, d)), np.zeros((1, d))
    goal = distance * direction[None, :]
    xs = [x[0].copy()]
    for _ in range(int(round(t_end / dt))):
        v_cmd = nominal_command(goal - x, TAU_X, V_MAX)
        x, v, _ = tracking_step(x, v, v_cmd, dt, V_MAX, A_MAX, TAU_V)
        xs.append(x[0].copy())
    return np.array(xs)


def _continuous_1d(distance: float, t_end: float, h: float = 2e-4):
    """RK4 on the continuous 1D closed loop s'' = sat(sat((D - s) / tau_x, v_max) - s') / tau_v, a_max)."""

    def sat(u, m):
        return max(-m, min(m, u))

    def f(s, w):
        return w, sat((sat((distance - s) / TAU_X, V_MAX) - w) / TAU_V, A_MAX)

    s = w = 0.0
    out = [0.0]
    n = int(round(t_end / h))
    for _ in range(n):
        k1 = f(s, w)
        k2 = f(s + h / 2 * k1[0], w + h / 2 * k1[1])
        k3 = f(s + h / 2 * k2[0], w + h / 2 * k2[1])
        k4 = f(s + h * k3[0], w + h * k3[1])
        s += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        w += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        out.append(s)
    return np.array(out), h


def _analytic_launch(t: np.ndarray) -> np.ndarray:
    """Distance flown from rest while the velocity command is saturated at v_max.

    Full acceleration until v = v_max - a_max tau_v (t1), then v = v_max - a_max tau_v e^{-(t - t1)/tau_v}.
    """
    t1 = (V_MAX - A_MAX * TAU_V) / A_MAX
    x1 = A_MAX * t1 * t1 / 2
    late = x1 + V_MAX * (t - t1) - A_MAX * TAU_V**2 * (1.0 - np.exp(-(t - t1) / TAU_V))
    return np.where(t <= t1, A_MAX * t * t / 2, late)


@pytest.mark.parametrize("dim", [2, 3])
def test_nominal_law_straight_flight_matches_continuous_reference(dim):
    rng = np.random.default_rng(10 + dim)
    u = rng.normal(size=dim)
    u /= np.linalg.norm(u)
    distance, t_end = 30.0, 16.0
    ref, h = _continuous_1d(distance, t_end)
    # the reference itself follows the closed form while the command is saturated
    t_ref = np.arange(len(ref)) * h
    launch = t_ref <= 5.0
    np.testing.assert_allclose(ref[launch], _analytic_launch(t_ref[launch]), atol=1e-7)
    errors = {}
    for dt in (0.05, 0.01):
        xs = _straight_flight(distance, dt, t_end, u)
        along = xs @ u
        lateral = xs - along[:, None] * u
        assert np.all(norms(lateral) <= 1e-12 * (1.0 + np.abs(along)))  # stays on the line
        t = np.arange(len(xs)) * dt
        ref_at = ref[np.round(t / h).astype(int)]
        errors[dt] = float(np.max(np.abs(along - ref_at)))
        # the full-acceleration phase (constant a) is exact
        first = t <= (V_MAX - A_MAX * TAU_V) / A_MAX + 1e-12
        np.testing.assert_allclose(along[first], A_MAX * t[first] ** 2 / 2, rtol=1e-12, atol=1e-12)
        # it ends at the goal
        assert abs(along[-1] - distance) < 0.02
    # zero-order hold of a Lipschitz loop: first-order convergence to the continuous solution,
    # the held command lagging by about half a period at up to v_max
    for dt, err in errors.items():
        assert err < V_MAX * dt / 2
    assert errors[0.01] < 0.3 * errors[0.05]


# ------------------------------------------------------------------ limits
def random_states(rng, b, dim):
    v = rng.normal(size=(b, dim))
    speed = rng.uniform(0.0, V_MAX, b)
    speed[: b // 8] = V_MAX  # on the limit exactly
    speed[b // 8 : b // 4] = 0.0
    v *= (speed / np.maximum(norms(v), 1e-300))[:, None]
    return rng.uniform(-100.0, 100.0, (b, dim)), v


@pytest.mark.parametrize("dim", [2, 3])
def test_speed_limit_holds_after_every_step_and_in_between(dim):
    rng = np.random.default_rng(20 + dim)
    b = 2000
    s = np.linspace(0.0, 1.0, 11)[:, None, None]
    for dt in np.concatenate([[1e-6, 0.2], rng.uniform(0.0, 0.2, 20)]):
        dt = float(max(dt, 1e-9))
        x, v = random_states(rng, b, dim)
        v_cmd = rng.normal(scale=10.0, size=(b, dim))
        x1, v1, acc = tracking_step(x, v, v_cmd, dt, V_MAX, A_MAX, TAU_V)
        assert np.all(norms(v1) <= V_MAX * (1 + 1e-12))
        # the velocity is linear in time between steps: check the intermediate instants
        assert np.all(norms(v + s * (v1 - v)) <= V_MAX * (1 + 1e-12))
        # the position is the integral of that linear velocity
        np.testing.assert_allclose(x1, x + (v + v1) * dt / 2, rtol=0, atol=1e-12)
        # commanded and realised accelerations are within a_max
        assert np.all(norms(acc) <= A_MAX * (1 + 1e-12))
        assert np.all(norms((v1 - v) / dt) <= A_MAX * (1 + 1e-9))
        # raw integration with any acceleration: realised |dv/dt| <= |a|, |v'| <= v_max
        a = rng.normal(scale=20.0, size=(b, dim))
        x2, v2 = integrate(x, v, a, dt, V_MAX)
        assert np.all(norms(v2) <= V_MAX * (1 + 1e-12))
        assert np.all(norms((v2 - v) / dt) <= norms(a) * (1 + 1e-9) + 1e-12)


def test_speed_limit_over_long_random_runs():
    rng = np.random.default_rng(5)
    b, dim = 256, 3
    x, v = random_states(rng, b, dim)
    for _ in range(300):
        dt = float(rng.uniform(1e-4, 0.2))
        x, v, _ = tracking_step(x, v, rng.normal(scale=5.0, size=(b, dim)), dt, V_MAX, A_MAX, TAU_V)
        assert np.all(norms(v) <= V_MAX * (1 + 1e-12))


def test_unsaturated_step_is_the_exact_double_integrator():
    rng = np.random.default_rng(6)
    x, v = random_states(rng, 500, 2)
    v *= 0.3
    a = rng.normal(size=(500, 2))
    a *= 1.0 / norms(a)[:, None]
    dt = 0.2  # |v + a dt| <= 0.9 + 0.2 < v_max
    x1, v1 = integrate(x, v, a, dt, V_MAX)
    np.testing.assert_allclose(v1, v + a * dt, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(x1, x + v * dt + a * dt * dt / 2, rtol=1e-14, atol=1e-12)


# ------------------------------------------------------------------ saturation and commands
def test_saturate_norm_keeps_direction_and_caps_the_norm():
    rng = np.random.default_rng(7)
    u = rng.normal(scale=5.0, size=(1000, 3))
    u[:10] = 0.0
    for limit in (0.5, 3.0, rng.uniform(0.1, 8.0, 1000)):
        out = saturate_norm(u, limit)
        lim = np.broadcast_to(limit, (1000,))
        np.testing.assert_allclose(norms(out), np.minimum(norms(u), lim), rtol=1e-12, atol=1e-15)
        # out = k u with 0 < k <= 1: same direction
        nz = norms(u) > 0
        k = np.einsum("ij,ij->i", out[nz], u[nz]) / norms(u[nz]) ** 2
        assert np.all((k > 0) & (k <= 1 + 1e-15))
        np.testing.assert_allclose(out[nz], k[:, None] * u[nz], rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(out[norms(u) <= lim], u[norms(u) <= lim])  # untouched below the limit
        assert np.all(out[~nz] == 0.0)


def test_nominal_command():
    rng = np.random.default_rng(8)
    for dim in (2, 3):
        x = rng.uniform(-100.0, 100.0, (1000, dim))
        g = x + rng.normal(scale=1.0, size=(1000, dim)) * rng.choice([0.01, 0.3, 5.0, 50.0], size=(1000, 1))
        cmd = nominal_command(g - x, TAU_X, V_MAX)
        raw = (g - x) / TAU_X
        close = norms(raw) <= V_MAX
        assert close.any() and (~close).any()
        np.testing.assert_array_equal(cmd[close], raw[close])  # exactly (goal - x) / tau_x when close
        np.testing.assert_allclose(norms(cmd[~close]), V_MAX, rtol=1e-12)  # saturated at v_max
        unit_dir = (g - x)[~close] / norms(g - x)[~close][:, None]
        np.testing.assert_allclose(cmd[~close], V_MAX * unit_dir, rtol=1e-12, atol=1e-12)
    # at the goal the command is zero
    np.testing.assert_array_equal(nominal_command(np.zeros((1, 2)), TAU_X, V_MAX), [[0.0, 0.0]])


def test_acceleration_command():
    rng = np.random.default_rng(9)
    v = rng.normal(size=(500, 3))
    v_cmd = rng.normal(scale=2.0, size=(500, 3))
    acc = acceleration_command(v_cmd, v, TAU_V, A_MAX)
    raw = (v_cmd - v) / TAU_V
    small = norms(raw) <= A_MAX
    np.testing.assert_array_equal(acc[small], raw[small])
    np.testing.assert_allclose(norms(acc[~small]), A_MAX, rtol=1e-12)
    np.testing.assert_allclose(acc[~small], A_MAX * raw[~small] / norms(raw[~small])[:, None], rtol=1e-12)


def test_tracking_step_saturates_the_velocity_command_first():
    x, v = np.zeros((1, 2)), np.zeros((1, 2))
    # a 30 m/s command acts like a 3 m/s one
    _, v_fast, a_fast = tracking_step(x, v, np.array([[30.0, 0.0]]), 0.05, V_MAX, 100.0, TAU_V)
    _, v_lim, a_lim = tracking_step(x, v, np.array([[3.0, 0.0]]), 0.05, V_MAX, 100.0, TAU_V)
    np.testing.assert_array_equal(a_fast, a_lim)
    np.testing.assert_allclose(a_lim, [[3.0 / TAU_V, 0.0]])
    np.testing.assert_array_equal(v_fast, v_lim)
    assert math.isclose(float(norms(v_lim)[0]), 3.0 / TAU_V * 0.05)


@pytest.mark.parametrize(
    "row",
    [
        [1.797e308, 1.797e308],
        [-1.797e308, 1.797e308],
        [1e308, 1e308],
        [1.797e308, 1e-300],
        [1.797e308, 0.0, -1.797e308],
    ],
)
def test_saturate_norm_keeps_the_direction_of_rows_up_to_dbl_max(row):
    u = np.array([row])
    out = saturate_norm(u, 3.0)
    direction = np.array(row) / np.max(np.abs(row))
    expected = 3.0 * direction / np.linalg.norm(direction)
    np.testing.assert_allclose(out[0], expected, rtol=1e-12)
