"""The shields of radar_avoid_gym.training.shield: the memory shield's guarantee over random histories,
the exactness of its cone projection and of its dead reckoning, and its parameters."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import radar_avoid_gym  # noqa: F401
from radar_avoid_gym.training.shield import (
    MemoryShield,
    ShieldedPolicy,
    ShieldParams,
    layout_for,
    project_cone,
    shield_actions,
)

TOL = 1e-5  # float32 output


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-12)


@st.composite
def histories(draw):
    """A random history: dim, T observations (velocity, axis, range) and T actions, plus a margin."""
    dim = draw(st.sampled_from([2, 3]))
    t = draw(st.integers(2, 30))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    vel = rng.normal(size=(t, dim)) * draw(st.sampled_from([0.05, 0.3, 1.0]))
    vel /= np.maximum(1.0, np.linalg.norm(vel, axis=1, keepdims=True))  # |v| <= v_max
    axis = _unit(rng.normal(size=(t, dim)))
    rng_norm = np.where(rng.random(t) < draw(st.floats(0.2, 1.0)), rng.uniform(0.0, 0.25, t), 1.0)
    actions = rng.normal(size=(t, dim)) * draw(st.sampled_from([0.3, 1.0, 5.0]))
    margin = draw(st.sampled_from([0.0, 0.5, 1.0, 3.0]))
    return dim, vel, axis, rng_norm, actions, margin


def _obs(layout, v, e, r):
    o = np.zeros(layout.size, dtype=np.float32)
    s = layout.slices
    o[s["velocity"]] = v
    o[s["radar_axis"]] = e
    o[s["ranges"]] = r
    o[s["goal_direction"]] = np.eye(len(v))[0]
    return o


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(histories(), st.booleans(), st.booleans(), st.booleans(), st.booleans())
def test_never_raises_a_component_toward_a_remembered_obstacle_inside_the_margin(hist, basic, braking, exempt, keep):
    """Over random histories: the output never points toward a remembered return inside its margin.

    The returns and positions are rebuilt here independently of the shield (trapezoid dead
    reckoning of the observed velocities; return = position + range * axis; a return strictly
    inside the current cone and nearer than the current range is refuted), with memory large
    enough to hold every return (capacity >= T, merge 0), so the check covers every return seen.
    """
    dim, vel, axis, rng_norm, actions, margin = hist
    p = ShieldParams(margin=margin, merge=0.0, capacity=64, braking=braking, cone_exempt=exempt, keep_speed=keep)
    cos_half = np.cos(np.radians(p.fov_deg) / 2)
    lay = layout_for(dim, 1, p)
    sh = MemoryShield(dim, 1, p, basic=basic)
    pos = np.zeros(dim)
    seen: list[np.ndarray] = []
    v_prev = None
    for t in range(len(vel)):
        o = _obs(lay, vel[t], axis[t], rng_norm[t])
        v = o[lay.slices["velocity"]].astype(float) * p.v_max
        e = _unit(o[lay.slices["radar_axis"]].astype(float))
        if v_prev is not None:
            pos = pos + (v_prev + v) * p.dt / 2
        v_prev = v
        r = float(o[lay.slices["ranges"]][0])
        in_cone = lambda q: (q - pos) @ e > (cos_half + 1e-6) * np.linalg.norm(q - pos)  # noqa: E731
        seen = [q for q in seen if not (in_cone(q) and np.linalg.norm(q - pos) < r * p.radar_range - p.refute_tol)]
        if r < 1.0:
            seen.append(pos + r * p.radar_range * e)
        a_in = actions[t].copy()
        out = sh(o[None], a_in[None], np.array([t == 0]))[0].astype(float)
        assert np.all(np.isfinite(out)) and np.linalg.norm(out) <= 1.0 + TOL
        n_in = a_in / max(1.0, np.linalg.norm(a_in))
        assert np.linalg.norm(out) <= np.linalg.norm(n_in) + TOL  # a projection never lengthens the command
        np.testing.assert_allclose(sh.position[0], pos, atol=1e-9)
        inside = []
        for q in seen:
            d = np.linalg.norm(q - pos)
            if d <= 1e-9:
                continue
            n = (q - pos) / d
            closing = max(float(v @ n), 0.0)
            if exempt and in_cone(q):
                continue  # left to the radar and eqs. 6-8
            if d < margin + (closing**2 / (2 * p.a_max) if braking else 0.0):
                inside.append(n)
                assert out @ n <= TOL, (t, out @ n)  # no component toward it ...
                assert out @ n <= max(0.0, n_in @ n) + TOL  # ... so never more than the policy asked
        if r < 1.0:  # never more toward the current return than eqs. 6-8 let through (rescaling included)
            a68 = shield_actions(o[None], n_in[None], lay, p)[0].astype(float) if basic else n_in
            assert out @ e <= max(float(a68 @ e), 0.0) + TOL, (t, out @ e, a68 @ e)
        if not inside and r >= 1.0 or (not inside and not basic):  # nothing to avoid: the command passes unchanged
            np.testing.assert_allclose(out, n_in, atol=TOL)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from([2, 3]), st.integers(1, 6), st.integers(0, 2**31 - 1))
def test_cone_projection_is_the_nearest_feasible_point(dim, m, seed):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=dim) * 2
    n = _unit(rng.normal(size=(m, dim)))
    out = project_cone(v, n)
    assert np.all(n @ out <= 1e-9)
    if np.all(n @ v <= 0):
        np.testing.assert_array_equal(out, v)
    # no feasible point is nearer to v: random feasible points, and the feasible points on a ring around out
    w = rng.normal(size=(4000, dim)) * 3
    w = np.vstack([w, out + _unit(rng.normal(size=(2000, dim))) * 1e-3])
    feas = np.all(w @ n.T <= 0, axis=1)
    d_out = np.linalg.norm(out - v)
    assert np.all(np.linalg.norm(w[feas] - v, axis=1) >= d_out - 1e-9)


@pytest.mark.parametrize("env_id", ["RadarAvoid2D-v0", "RadarAvoid3D-v0"])
def test_dead_reckoning_follows_the_env(env_id):
    """The shield's position from the observed velocities matches the env's over up to 300 steps."""
    env = gym.make(env_id)
    u = env.unwrapped
    sh = MemoryShield(u.dim, 1, ShieldParams.from_env(u))
    obs, info = env.reset(seed=4)
    start = np.asarray(info["position"], dtype=float)
    sh.observe(obs[None], np.array([True]))
    rng = np.random.default_rng(0)
    for _ in range(300):
        obs, _, term, trunc, info = env.step(rng.uniform(-1, 1, size=u.dim))
        if term or trunc:
            break
        sh.observe(obs[None])
        np.testing.assert_allclose(sh.position[0] + start, info["position"], atol=2e-3)


def test_memory_shield_blocks_a_turn_toward_a_tree_out_of_the_cone():
    """A tree seen ahead, then passed: a later command toward it (outside the cone now) is cut."""
    p = ShieldParams(margin=1.0)
    lay = layout_for(2, 1, p)
    sh = MemoryShield(2, 1, p)
    # at rest at the origin, the radar sees a return 0.6 m ahead along +x
    sh(_obs(lay, [0.0, 0.0], [1.0, 0.0], 0.6 / 15)[None], np.zeros((1, 2)), np.array([True]))
    # now the radar looks along +y and sees nothing; the policy asks for +x (toward the remembered tree)
    out = sh(_obs(lay, [0.0, 0.0], [0.0, 1.0], 1.0)[None], np.array([[1.0, 0.5]]))[0]
    assert abs(out[0]) < 1e-6 and out[1] == pytest.approx(1.0, abs=1e-6)  # slides along it at the asked speed
    slow = MemoryShield(2, 1, ShieldParams(margin=1.0, keep_speed=False))
    slow(_obs(lay, [0.0, 0.0], [1.0, 0.0], 0.6 / 15)[None], np.zeros((1, 2)), np.array([True]))
    out2 = slow(_obs(lay, [0.0, 0.0], [0.0, 1.0], 1.0)[None], np.array([[1.0, 0.5]]))[0]
    assert abs(out2[0]) < 1e-6 and out2[1] == pytest.approx(0.5 / np.hypot(1.0, 0.5), abs=1e-6)  # the projection
    # eqs. 6-8 alone let it through
    plain = shield_actions(_obs(lay, [0.0, 0.0], [0.0, 1.0], 1.0)[None], np.array([[1.0, 0.5]]), lay, p)[0]
    assert plain[0] > 0.8
    # a new episode forgets the tree
    out = sh(_obs(lay, [0.0, 0.0], [0.0, 1.0], 1.0)[None], np.array([[1.0, 0.5]]), np.array([True]))[0]
    assert out[0] > 0.8


def test_a_return_the_radar_now_contradicts_is_forgotten():
    p = ShieldParams()
    lay = layout_for(2, 1, p)
    sh = MemoryShield(2, 1, p)
    sh.observe(_obs(lay, [0.0, 0.0], [1.0, 0.0], 3.0 / 15)[None], np.array([True]))  # a return 3 m along +x
    assert len(sh.memory(0)) == 1
    sh.observe(_obs(lay, [0.0, 0.0], [0.0, 1.0], 1.0)[None])  # looking along +y: not in the cone, kept
    assert len(sh.memory(0)) == 1
    sh.observe(_obs(lay, [0.0, 0.0], [1.0, 0.0], 5.0 / 15)[None])  # along +x the nearest is 5 m: the 3 m one is gone
    np.testing.assert_allclose(sh.memory(0), [[5.0, 0.0]], atol=1e-6)


def test_shielded_policy_memory_on_the_env():
    env = gym.make("RadarAvoid2D-v0", density=0.05)
    u = env.unwrapped

    class Straight:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.tile([1.0, 0.0], (np.atleast_2d(obs).shape[0], 1)), None

    pol = ShieldedPolicy(Straight(), 2, 1, ShieldParams.from_env(u), memory=True)
    assert pol.name.startswith("memshield")
    obs, _ = env.reset(seed=1)
    start = True
    for _ in range(100):
        act, _ = pol.predict(obs, episode_start=np.array([start]))
        start = False
        assert act.shape == (2,) and np.linalg.norm(act) <= 1 + 1e-6
        obs, _, te, tr, _ = env.step(act)
        if te or tr:
            break


@pytest.mark.parametrize(
    "kw",
    [
        {"margin": -1.0},
        {"dt": 0.0},
        {"merge": float("nan")},
        {"capacity": 0},
        {"capacity": 2.5},
        {"v_max": float("inf")},
    ],
)
def test_bad_params_are_refused(kw):
    name = next(iter(kw))
    with pytest.raises(ValueError, match=name):
        ShieldParams(**kw)


def test_params_from_env_and_round_trip():
    env = gym.make("RadarAvoid2D-v0", dt=0.01, r_avoid=0.5)
    p = ShieldParams.from_env(env, margin=2.0)
    assert p.dt == 0.01 and p.r_avoid == 0.5 and p.margin == 2.0
    assert ShieldParams(**p.as_dict()).as_dict() == p.as_dict()
    # the four constants of older agent json files still load
    assert ShieldParams(radar_range=15.0, v_max=3.0, a_max=3.0, r_avoid=1.0).margin == ShieldParams().margin
