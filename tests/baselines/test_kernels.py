"""The compiled laws (``baselines/kernels.py``) against their former numpy implementation
(``numpy_laws``): perception, commands, recurrent state and actions, on many observations and
over sequences of steps, for every law and parameter choice; and the numpy extension point."""

from __future__ import annotations

import zlib

import gymnasium as gym
import numpy as np
import pytest
from numpy_laws import command as numpy_command
from numpy_laws import perceive as numpy_perceive
from numpy_laws import predict as numpy_predict

import radar_avoid_gym  # noqa: F401
from radar_avoid_gym import dynamics
from radar_avoid_gym.baselines import LAWS, ReactivePolicy, make_policy
from radar_avoid_gym.baselines import kernels as K
from radar_avoid_gym.baselines.laws import APPLY_MODES, Turn2DLaw
from radar_avoid_gym.baselines.policy import BIN_READINGS, Perception
from radar_avoid_gym.envs.setup import build_config
from radar_avoid_gym.evaluation import rollout
from radar_avoid_gym.geometry.primitives import Box, Circle
from radar_avoid_gym.geometry.world import World
from radar_avoid_gym.observation import ObservationLayout

TOL = 1e-12
FLOAT32_ULP = 2.0**-23  # actions are below 1 in norm

#: (law, dim, parameters): every law and every parameter choice that changes the arithmetic
LAW_CASES = (
    [("nominal", d, {}) for d in (2, 3)]
    + [("basic", d, {}) for d in (2, 3)]
    + [("random", d, p) for d in (2, 3) for p in ({}, {"require_detection": False}, {"v_mag": 1.0, "v_min": 0.5})]
    + [("turn", 2, {"apply": a}) for a in APPLY_MODES]
    + [("turn", 2, {"direction": "left", "gamma_deg": 30.0}), ("turn", 2, {"gamma_deg": 180.0, "v_mag": 0.5})]
    + [("turn_follow", 2, {"apply": a}) for a in APPLY_MODES]
    + [("turn_follow", 2, {"direction": "left", "gamma_deg": 120.0})]
    + [("safe", 2, {}), ("safe", 2, {"direction": "left", "gamma_deg": 60.0, "evade_distance": 0.3, "v_min": 0.5})]
    + [("turn", 3, {"apply": a}) for a in APPLY_MODES]
    + [("turn", 3, {"gamma_deg": 40.0}), ("turn", 3, {"gamma_deg": 180.0})]
    + [("perpendicular", 3, {"apply": a}) for a in APPLY_MODES]
    + [("perpendicular", 3, {"direction": "cw", "gamma_deg": 120.0})]
    + [("climb", 3, {}), ("climb", 3, {"climb_step": 0.5, "v_climb": 1.0, "v_min": 0.5})]
    + [
        ("combined", 3, {"augmentation": aug, "apply": a})
        for aug in ("perpendicular", "cone")
        for a in ("k_avoid", "modification")
    ]
    + [
        ("combined", 3, {"direction": "cw", "gamma_deg": 180.0, "climb_step": 0.5, "v_min": 0.5}),
        ("combined", 3, {"augmentation": "cone", "gamma_deg": 180.0}),
    ]
    + [
        ("random_cycle", d, p)
        for d in (2, 3)
        for p in ({}, {"require_detection": False, "hold": 0.2, "cycle_margin": 2.0})
    ]
)
#: radar and perception options common to every law: (radar bins, law parameters)
READINGS = [
    (1, {}),
    (1, {"conservative_r_cr": True, "r_avoid": 0.5}),
    (3, {}),
    (4, {"bin_reading": "min_range", "conservative_r_cr": True}),
    (5, {"conservative_r_cr": True, "r_avoid": 2.0}),
]
STATEFUL = {"safe", "climb", "combined", "random_cycle"}


def _law(name: str, dim: int, bins: int = 1, seed: int = 0, **params) -> ReactivePolicy:
    cfg = build_config(dim, radar_bins=bins)
    size = ObservationLayout(dim, bins, cfg.radar.range, cfg.vehicle.v_max).size
    obs_space = gym.spaces.Box(-1.0, 1.0, (size,))
    act_space = gym.spaces.Box(-1.0, 1.0, (dim,))
    return make_policy(name, observation_space=obs_space, action_space=act_space, config=cfg, seed=seed, **params)


def _unit(rng: np.random.Generator, n: int, d: int) -> np.ndarray:
    u = rng.normal(size=(n, d))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def _observations(law: ReactivePolicy, n: int, rng: np.random.Generator, garbage: bool = False) -> np.ndarray:
    """Observations (n, size) float32 as the env builds them: detections in some bins or none,
    moving and at rest, velocities toward and away from the obstacle, vertical axes (3D), goals
    near and far; with ``garbage`` a few rows of NaN and infinite entries."""
    lay, d, cfg = law.layout, law.dim, law.config
    r_max, v_max = cfg.radar.range, cfg.vehicle.v_max
    ranges = np.where(rng.random((n, lay.bins)) < 0.6, rng.uniform(0.0, r_max, (n, lay.bins)), r_max)
    ranges[rng.random(n) < 0.15] = r_max  # nothing in sight
    near = rng.random(n) < 0.3
    ranges[near] = np.minimum(ranges[near], rng.uniform(0.2, 2.5, (near.sum(), 1)))  # inside r_cr + r_avoid
    axis = _unit(rng, n, d)
    vel = axis * rng.uniform(0.0, v_max, (n, 1))
    turned = rng.random(n) < 0.3
    vel[turned] = _unit(rng, int(turned.sum()), d) * rng.uniform(0.0, v_max, (int(turned.sum()), 1))
    slow = rng.random(n) < 0.3
    vel[slow] *= rng.uniform(0.0, 0.08, (int(slow.sum()), 1))  # near hover, below v_min
    vel[rng.random(n) < 0.1] = 0.0  # at rest: the axis is the frozen one
    pos = rng.uniform(-50.0, 50.0, (n, d))
    if d == 3:
        pos[:, 2] = rng.uniform(0.0, 110.0, n)
        vertical = rng.random(n) < 0.08
        axis[vertical] = [0.0, 0.0, 1.0]
        axis[vertical & (rng.random(n) < 0.5)] = [0.0, 0.0, -1.0]
    goal = pos + _unit(rng, n, d) * rng.uniform(0.0, 150.0, (n, 1))
    at_goal = rng.random(n) < 0.03
    goal[at_goal] = pos[at_goal]
    if d == 3:
        up = rng.random(n) < 0.05  # the goal straight above: no horizontal reference
        goal[up] = pos[up] + [0.0, 0.0, 5.0]
    obs = lay.build(ranges, axis, vel, pos, goal)
    if garbage:
        bad = rng.choice(n, size=max(4, n // 20), replace=False)
        cols = rng.integers(0, lay.size, len(bad))
        obs[bad, cols] = rng.choice([np.nan, np.inf, -np.inf], len(bad))
    return obs


def _assert_perception_equal(got: Perception, want: Perception) -> None:
    for name in Perception.__dataclass_fields__:
        g, w = getattr(got, name), getattr(want, name)
        if w is None:
            assert g is None, name
            continue
        if w.dtype == bool:
            np.testing.assert_array_equal(g, w, err_msg=name)
        else:
            np.testing.assert_allclose(g, w, rtol=TOL, atol=TOL, equal_nan=True, err_msg=name)


def _case_id(case) -> str:
    name, dim, params = case
    return f"{name}-{dim}D-" + ",".join(f"{k}={v}" for k, v in params.items())


@pytest.mark.parametrize("bins,reading", READINGS, ids=[f"bins{b}-{','.join(r)}" for b, r in READINGS])
@pytest.mark.parametrize("case", LAW_CASES, ids=[_case_id(c) for c in LAW_CASES])
def test_compiled_law_equals_the_numpy_law_over_a_sequence(case, bins, reading):
    name, dim, params = case
    law = _law(name, dim, bins, seed=11, **params, **reading)
    rng = np.random.default_rng(zlib.crc32(f"{_case_id(case)}-{bins}-{reading}".encode()))
    ref_rng = np.random.default_rng(11)
    n, steps = 160, 8
    state = ref_state = None
    phases = set()
    for t in range(steps):
        obs = _observations(law, n, rng)
        start = None
        if t == 3:
            start = rng.random(n) < 0.3
        elif t == 6:
            start = np.array([True])  # one flag for the whole batch
        # eqs. 5-8
        p, p_ref = law.perceive(obs), numpy_perceive(law, obs)
        _assert_perception_equal(p, p_ref)
        # the command on the same perception, state and draws
        st = law._prepare_state(state, start, n)
        draws = rng.random((n, law.random_draws))
        v, st_new = law._command(p, st, draws)
        v_ref, st_ref = numpy_command(law, p_ref, st.copy(), draws)
        np.testing.assert_allclose(v, v_ref, rtol=TOL, atol=TOL)
        np.testing.assert_allclose(st_new, st_ref, rtol=TOL, atol=TOL)
        # predict, each with its own recurrent state and generator
        a, state = law.predict(obs, state=state, episode_start=start)
        a_ref, ref_state, _ = numpy_predict(law, obs, ref_rng, state=ref_state, episode_start=start)
        assert a.dtype == np.float32 and a.shape == (n, dim)
        np.testing.assert_allclose(a, a_ref, rtol=0.0, atol=2 * FLOAT32_ULP)
        assert np.mean(a == a_ref) > 0.99
        if law.state_size:
            np.testing.assert_allclose(state, ref_state, rtol=TOL, atol=TOL)
            phases |= set(np.unique(state[:, 0]).tolist())
        else:
            assert state is None and ref_state is None
    if name in ("safe", "climb", "combined"):
        assert {0.0, 1.0, 2.0} <= phases  # the sequence went through every phase


@pytest.mark.parametrize("case", LAW_CASES, ids=[_case_id(c) for c in LAW_CASES])
def test_compiled_law_maps_garbage_like_the_numpy_law(case):
    name, dim, params = case
    law = _law(name, dim, 3 if dim == 2 else 1, seed=5, **params)
    rng = np.random.default_rng(99)
    obs = _observations(law, 300, rng, garbage=True)
    with np.errstate(invalid="ignore", over="ignore"):
        p, p_ref = law.perceive(obs), numpy_perceive(law, obs)
        _assert_perception_equal(p, p_ref)
        a, _ = law.predict(obs)
        a_ref, _, v_ref = numpy_predict(law, obs, np.random.default_rng(5))
    assert not np.all(np.isfinite(v_ref))  # some commands were NaN or infinite ...
    assert np.all(np.isfinite(a)) and np.all(np.linalg.norm(a.astype(float), axis=1) <= 1.0)  # ... no action is
    np.testing.assert_allclose(a, a_ref, rtol=0.0, atol=2 * FLOAT32_ULP)


def test_single_observations_equal_the_batch_for_every_law():
    for name, info in LAWS.items():
        for dim, cls in info.classes.items():
            if cls.law_kernel is None:
                continue
            batch, single = _law(name, dim, seed=2), _law(name, dim, seed=2)
            obs = _observations(batch, 12, np.random.default_rng(4))
            a, st = batch.predict(obs)
            for i in range(len(obs)):
                ai, si = single.predict(obs[i])
                assert ai.shape == (dim,) and ai.dtype == np.float32
                np.testing.assert_array_equal(ai, a[i])
                if batch.state_size:
                    np.testing.assert_array_equal(si, st[i : i + 1])


@pytest.mark.parametrize(
    "name,kw,steps",
    [
        ("safe", {}, 400),
        ("random_cycle", {}, 400),
        ("climb", {}, 900),
        ("combined", {}, 900),
    ],
)
def test_closed_loop_flight_equals_the_numpy_law(name, kw, steps):
    """Fly the compiled law and feed every observation to the numpy law too: same actions and
    the same recurrent state at every step, through brake, manoeuvre and cruise."""
    if name in ("safe", "random_cycle"):
        env = gym.make(
            "RadarAvoid2D-v0",
            field=World(2, [Circle((12.0, 0.0), 0.5)]),
            start=(0.0, 0.0),
            goal=(25.0, 0.0),
            max_episode_steps=steps,
        )
    else:
        house = Box((12.0, 0.0, 4.0), (2.0, 30.0, 4.0))
        env = gym.make(
            "RadarAvoid3D-v0",
            field=World(3, [house]),
            start=(0.0, 0.0, 5.0),
            goal=(25.0, 0.0, 5.0),
            max_episode_steps=steps,
        )
    law = make_policy(name, env, seed=3, **kw)
    ref_rng = np.random.default_rng(3)
    obs, _ = env.reset(seed=0)
    state = ref_state = None
    phases = []
    for _ in range(steps):
        a, state = law.predict(obs, state=state)
        a_ref, ref_state, _ = numpy_predict(law, obs, ref_rng, state=ref_state)
        np.testing.assert_allclose(a, a_ref, rtol=0.0, atol=2 * FLOAT32_ULP)
        np.testing.assert_allclose(state, ref_state, rtol=TOL, atol=TOL)
        phases.append(state[0, 0])
        obs, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    if name == "random_cycle":
        assert max(phases) > 0.0  # column 0 is the kick's time left: it fired
    else:
        assert info["is_success"] and {0.0, 1.0, 2.0} <= set(phases)


def test_rollout_is_unchanged_against_the_numpy_law():
    """A whole evaluation episode of the compiled ``turn`` law equals the numpy law's."""

    class NumpyTurn(Turn2DLaw):
        def _command(self, p, state, draws):
            return numpy_command(self, numpy_perceive(self, self._last), state, draws)

        def predict(self, observation, state=None, episode_start=None, deterministic=False):
            self._last = np.asarray(observation).reshape(-1, self.layout.size)
            return super().predict(observation, state, episode_start, deterministic)

    env = gym.make(
        "RadarAvoid2D-v0", field="forest", density=0.03, start=(0.0, 0.0), goal=(40.0, 0.0), max_episode_steps=400
    )
    ours, _ = rollout(make_policy("turn", env, seed=0), env, 0)
    theirs, _ = rollout(
        NumpyTurn(env.observation_space, env.action_space, make_policy("turn", env).config, seed=0), env, 0
    )
    assert (ours.success, ours.collision, ours.steps) == (theirs.success, theirs.collision, theirs.steps)
    assert ours.min_clearance == pytest.approx(theirs.min_clearance, abs=1e-5)


# ---------------------------------------------------------------------------- pieces
def _rows(dim: int) -> np.ndarray:
    rng = np.random.default_rng(7 + dim)
    big = np.finfo(float).max
    rows = rng.normal(size=(3000, dim)) * 10.0 ** rng.uniform(-300, 300, (3000, 1))
    extreme = [
        np.full(dim, big),
        np.r_[big, -big, np.zeros(dim - 2)],
        np.zeros(dim),
        np.r_[np.nan, np.ones(dim - 1)],
        np.r_[np.inf, np.ones(dim - 1)],
        np.r_[-np.inf, np.inf, np.zeros(dim - 2)],
        np.full(dim, np.nan),
        np.r_[0.6, 0.8, np.zeros(dim - 2)],
        np.r_[1e154, 1e154, np.zeros(dim - 2)],
    ]
    return np.vstack([rows, extreme])


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("limit", [3.0, K.ACTION_NORM_LIMIT])
def test_row_saturation_is_the_numpy_saturation(dim, limit):
    u = _rows(dim)
    with np.errstate(invalid="ignore"):
        want = dynamics.saturate_norm(u, limit)
    got = u.copy()
    for r in range(len(got)):
        K.saturate_row(got[r], dim, limit)
    np.testing.assert_allclose(got, want, rtol=4 * np.finfo(float).eps, atol=0.0, equal_nan=True)
    assert np.isnan(got[-6, 0]) and got[-6, 1] == 1.0  # a NaN row is left as it is (numpy's rule)


def test_actions_clean_and_saturate_like_numpy():
    with np.errstate(invalid="ignore", over="ignore"):
        v = _rows(3) * 3.0
        want = dynamics.saturate_norm(np.where(np.isfinite(v), v, 0.0) / 3.0, K.ACTION_NORM_LIMIT).astype(np.float32)
    got = K.actions(v, 3.0)
    assert got.dtype == np.float32 and np.all(np.isfinite(got))
    assert np.all(np.linalg.norm(got.astype(float), axis=1) <= 1.0)
    np.testing.assert_allclose(got, want, rtol=0.0, atol=FLOAT32_ULP)


def test_kernel_codes_follow_the_python_names():
    assert [getattr(K, f"APPLY_{m.upper()}") for m in APPLY_MODES] == [0.0, 1.0, 2.0, 3.0]
    assert [K.READ_BEARING, K.READ_MIN_RANGE] == [float(BIN_READINGS.index(r)) for r in ("bearing", "min_range")]
    assert K.P == tuple(range(len(K.Params._fields))) and K.C == tuple(range(len(K.Cols._fields)))
    assert K.Percept._fields == tuple(Perception.__dataclass_fields__)
    with pytest.raises(ValueError, match="unknown kernel parameter"):
        K.param_vector(v_maxx=1.0)
    codes = {cls.law_kernel for info in LAWS.values() for cls in info.classes.values() if cls.law_kernel is not None}
    assert len(codes) == 12  # one compiled command per law class
    law = _law("turn", 2)
    p = law.perceive(_observations(law, 4, np.random.default_rng(0)))
    with pytest.raises(ValueError, match="unknown law code"):
        K.commands(
            99,
            K.Percept(*[np.zeros(4) if getattr(p, f) is None else getattr(p, f) for f in K.Percept._fields]),
            np.zeros((4, 0)),
            np.zeros((4, 0)),
            K.param_vector(v_max=3.0),
        )


def test_changed_parameters_take_effect():
    law, fresh = _law("turn", 2, v_mag=2.0), _law("turn", 2, v_mag=1.0, apply="critical")
    obs = _observations(law, 200, np.random.default_rng(1))
    before = law.predict(obs)[0]
    law.v_mag, law.apply = 1.0, "critical"
    np.testing.assert_array_equal(law.predict(obs)[0], fresh.predict(obs)[0])
    assert not np.array_equal(before, fresh.predict(obs)[0])


# ---------------------------------------------------------------------------- the numpy extension point
class _Double(ReactivePolicy):
    """A user law in numpy: twice the nominal command (saturated by predict)."""

    name = "double"
    state_size = 1

    def _command(self, p, state, draws):
        st = state.copy()
        st[:, 0] += 1.0
        return 2.0 * p.v_nom, st


class _Mirrored(Turn2DLaw):
    """A subclass of a compiled law with its own ``_command`` on top of the compiled one."""

    def _command(self, p, state, draws):
        v, st = super()._command(p, state, draws)
        return v * np.array([-1.0, 1.0]), st


def test_numpy_laws_written_by_users_still_work():
    cfg = build_config(2)
    env = gym.make("RadarAvoid2D-v0")
    user = _Double(env.observation_space, env.action_space, cfg)
    obs = _observations(user, 50, np.random.default_rng(2))
    a, st = user.predict(obs)
    p = numpy_perceive(user, obs)
    want = dynamics.saturate_norm(2.0 * p.v_nom / cfg.vehicle.v_max, K.ACTION_NORM_LIMIT).astype(np.float32)
    np.testing.assert_allclose(a, want, atol=FLOAT32_ULP)
    np.testing.assert_array_equal(st, np.ones((50, 1)))
    a1, st1 = user.predict(obs[0], state=st[:1])
    assert a1.shape == (2,) and st1[0, 0] == 2.0
    # a compiled law's subclass with its own _command runs it, on the compiled command
    mirrored, turn = _Mirrored(env.observation_space, env.action_space, cfg), make_policy("turn", env)
    v_turn, _ = numpy_command(turn, numpy_perceive(turn, obs), np.zeros((50, 0)), np.zeros((50, 0)))
    want = dynamics.saturate_norm(v_turn * [-1.0, 1.0] / cfg.vehicle.v_max, K.ACTION_NORM_LIMIT).astype(np.float32)
    np.testing.assert_allclose(mirrored.predict(obs)[0], want, atol=2 * FLOAT32_ULP)
    assert not np.allclose(mirrored.predict(obs)[0], turn.predict(obs)[0])
    with pytest.raises(NotImplementedError):
        ReactivePolicy(env.observation_space, env.action_space, cfg).predict(obs)
