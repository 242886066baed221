"""Hostile inputs: urban grids of every documented size, huge endpoints, copies and pickles of
the envs, the one meaning of ``max_episode_steps``, bounded allocations, actions near DBL_MAX,
and arguments that used to be accepted silently (bools as numbers, ``seed=True``, a preset's
options leaking into another field)."""

from __future__ import annotations

import copy
import math
import pickle
import re
import subprocess
import sys
import tracemalloc

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import radar_avoid_gym
from radar_avoid_gym.envs.vector import MAX_NUM_ENVS, RadarAvoid2DVectorEnv, RadarAvoid3DVectorEnv
from radar_avoid_gym.fields import generate_field
from radar_avoid_gym.fields.base import MAX_OBSTACLES
from radar_avoid_gym.fields.urban import default_goal_offset
from radar_avoid_gym.geometry.packed import MAX_EXTENT

IDS = radar_avoid_gym.ENV_IDS
VECTOR = {"RadarAvoid2D-v0": RadarAvoid2DVectorEnv, "RadarAvoid3D-v0": RadarAvoid3DVectorEnv}


def _dim(env_id: str) -> int:
    return 3 if "3D" in env_id else 2


def _z(env_id: str, z: float = 5.0) -> tuple:
    return (z,) if _dim(env_id) == 3 else ()


# ------------------------------------------------------------------ 7. urban grids
def test_urban_default_goal_is_another_intersection_for_every_documented_size():
    # every documented block_size (2..500 m) and street_width (4..200 m), integer metres
    periods = [b + 10.0 for b in range(2, 501)] + [20.0 + w for w in range(4, 201)]
    for period in periods:
        off = default_goal_offset(period)
        k = off / period
        assert np.array_equal(k, np.round(k)), period  # an intersection: it lies in the streets
        assert np.hypot(*off) >= min(period, 58.0), period  # never the start, farther than any goal_radius (<= 50)
    np.testing.assert_array_equal(default_goal_offset(30.0), [90.0, 60.0])  # the default grid: unchanged
    np.testing.assert_array_equal(default_goal_offset(160.0), [160.0, 0.0])  # was (0, 0): the start


@pytest.mark.parametrize("dim", [2, 3])
def test_urban_generates_every_documented_block_size_and_street_width(dim):
    z = (5.0,) if dim == 3 else ()
    for b in range(2, 501, 7):
        f = generate_field("urban", dim, np.random.default_rng(b), block_size=float(b))
        assert np.linalg.norm(f.goal - f.start) > 50.0, b
    for w in range(4, 201, 7):
        f = generate_field("urban", dim, np.random.default_rng(w), street_width=float(w), start=(3.0, 4.0) + z)
        assert np.linalg.norm(f.goal - f.start) > 50.0, w


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize(
    "options",
    [
        {"block_size": 150.0},
        {"block_size": 149.0},
        {"block_size": 500.0},
        {"street_width": 140.0},
        {"street_width": 200.0},
        {"block_size": 500.0, "street_width": 200.0},
        {"block_size": 2.0, "street_width": 4.0},
    ],
)
def test_urban_make_reset_and_step_at_the_documented_extremes(env_id, options):
    env = gym.make(env_id, field="urban", goal_radius=50.0, **options)
    obs, info = env.reset(seed=0)
    assert info["goal_distance"] > 50.0
    for _ in range(3):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        assert np.isfinite(r) and env.observation_space.contains(obs)


@pytest.mark.parametrize("env_id", IDS)
def test_default_endpoints_within_goal_radius_are_refused_at_make_not_at_reset(env_id):
    # the dry run at make() checks the generator's default endpoints too (here the default goal
    # (100, 100) against a given start 5 m from it), not only a pair of given ones
    for field in ("empty", "forest"):
        with pytest.raises(ValueError, match="5 m apart, within goal_radius 10 m"):
            gym.make(
                env_id,
                field=field,
                start=(100.0, 95.0) + _z(env_id, 20.0 if field == "empty" else 5.0),
                goal_radius=10.0,
            )


# ------------------------------------------------------------------ 8. huge endpoints
@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("name", ["start", "goal"])
@pytest.mark.parametrize("x", [1e155, -1.4e154, MAX_EXTENT * (1 + 1e-12), 1e308])
def test_endpoints_beyond_the_extent_cap_are_refused_at_make(env_id, name, x):
    point = (x, 0.0) + _z(env_id)
    with pytest.raises(
        ValueError, match=re.escape(f"{name} coordinates must lie in [-{MAX_EXTENT:g}, {MAX_EXTENT:g}]")
    ):
        gym.make(env_id, field="empty", **{name: point})
    with pytest.raises(ValueError, match=name):
        VECTOR[env_id](num_envs=2, field="empty", **{name: point})
    with pytest.raises(ValueError, match=rf"{name} coordinates must lie in"):
        generate_field("empty", _dim(env_id), np.random.default_rng(0), **{name: point})


@pytest.mark.parametrize("env_id", IDS)
def test_endpoints_far_apart_inside_the_cap_give_finite_rewards(env_id):
    far = MAX_EXTENT - 50.0
    env = gym.make(env_id, field="empty", start=(-far, -far) + _z(env_id), goal=(far, far) + _z(env_id))
    obs, info = env.reset(seed=0)
    assert info["goal_distance"] == pytest.approx(2 * far * math.sqrt(2))
    for _ in range(5):
        obs, r, term, trunc, info = env.step(np.ones(_dim(env_id), np.float32))
        assert np.isfinite(r) and np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    assert info["reward_terms"]["progress"] > 0


# ------------------------------------------------------------------ 9. copies and pickles
def _copies():
    return {"pickle": lambda e: pickle.loads(pickle.dumps(e)), "deepcopy": copy.deepcopy}


def _actions(space: gym.spaces.Box, n: int, seed: int) -> list:
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1.0, 1.0, space.shape).astype(np.float32) for _ in range(n)]


def _assert_steps_alike(a, b, actions, vector: bool = False) -> None:
    for k, act in enumerate(actions):
        out_a, out_b = a.step(act), b.step(act)
        assert data_equivalence(out_a, out_b, exact=True), k
        if not vector and (out_a[2] or out_a[3]):
            assert data_equivalence(a.reset(), b.reset(), exact=True)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
@pytest.mark.parametrize("steps_before", [0, 25])
def test_single_env_copy_steps_like_its_original(env_id, how, steps_before):
    env = gym.make(
        env_id, max_episode_steps=60, radar_range_noise=0.2, radar_miss_prob=0.1
    )  # noise: the rngs travel too
    env.reset(seed=3)
    for a in _actions(env.action_space, steps_before, 1):
        env.step(a)
    twin = _copies()[how](env)
    assert type(twin.unwrapped) is type(env.unwrapped) and twin.unwrapped is not env.unwrapped
    _assert_steps_alike(env, twin, _actions(env.action_space, 80, 2))  # through a truncation and a reset


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_single_env_copy_is_independent_of_its_original(env_id, how):
    env = gym.make(env_id)
    env.reset(seed=0)
    env.step(np.ones(_dim(env_id), np.float32))
    twin = _copies()[how](env)
    core, twin_core = env.unwrapped.core, twin.unwrapped.core
    state, rng_state = core.state.copy(), env.unwrapped.np_random.bit_generator.state
    # the copy's column views look into the copy's own state buffer
    for name in ("position", "velocity", "goal", "ranges", "goal_distance"):
        assert np.shares_memory(getattr(twin_core, name), twin_core.state), name
        assert not np.shares_memory(getattr(twin_core, name), core.state), name
    assert twin_core.rngs[0] is twin.unwrapped.np_random
    for a in _actions(twin.action_space, 10, 5):  # the copy flies on ...
        twin.step(a)
    twin.reset(seed=9)  # ... and draws a new field
    np.testing.assert_array_equal(core.state, state)  # the original did not move
    assert env.unwrapped.np_random.bit_generator.state == rng_state
    assert not np.array_equal(twin_core.state, state)


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_test_pickle_env(env_id):
    # Gymnasium's own test_pickle_env (tests/envs/test_envs.py), on the registered env
    env = gym.make(env_id)
    action = env.action_space.sample()
    env_reset = env.reset(seed=123)
    env_step = env.step(action)
    pickled_env = pickle.loads(pickle.dumps(env))
    pickle_reset = pickled_env.reset(seed=123)
    pickle_step = pickled_env.step(action)
    assert data_equivalence(env_reset, pickle_reset)
    assert data_equivalence(env_step, pickle_step)
    env.close()
    pickled_env.close()


def test_a_copy_leaves_the_human_render_window_behind():
    env = gym.make("RadarAvoid2D-v0", field="empty")
    window = (lambda: None, None)  # stands for the matplotlib window: not picklable
    env.unwrapped._figure_window = window
    env.reset(seed=0)
    for twin in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        assert twin.unwrapped._figure_window is None
    assert env.unwrapped._figure_window is window
    env.unwrapped._figure_window = None


def test_a_copy_before_the_first_reset_and_the_fixed_world_env_copy():
    from radar_avoid_gym.scenarios import paper_wall

    for env in (
        gym.make("RadarAvoid2D-v0"),
        gym.make("RadarAvoid2D-v0", field=paper_wall(), start=(10.0, 0.0), goal=(100.0, 100.0)),
    ):
        twin = copy.deepcopy(env)
        assert data_equivalence(env.reset(seed=1), twin.reset(seed=1), exact=True)
        _assert_steps_alike(env, twin, _actions(env.action_space, 20, 0))


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_vector_env_copy_steps_like_its_original_and_is_independent(env_id, how):
    n = 4
    env = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", max_episode_steps=15, radar_range_noise=0.2
    )
    env.reset(seed=0)
    for a in _actions(env.action_space, 7, 1):
        env.step(a)
    twin = _copies()[how](env)
    assert twin.sub_env(2)._vec is twin and twin.sub_env(2).np_random is twin.core.rngs[2]
    for name in ("position", "velocity", "goal_distance"):
        assert np.shares_memory(getattr(twin.core, name), twin.core.state), name
    # rewards, positions, autoresets with new fields: the copy steps like the original
    _assert_steps_alike(env, twin, _actions(env.action_space, 40, 2), vector=True)
    state, rngs = env.core.state.copy(), [r.bit_generator.state for r in env.rngs]
    rewards = []
    for a in _actions(twin.action_space, 20, 3):
        obs, reward, *_, info = twin.step(a)
        rewards.append(reward)
        np.testing.assert_array_equal(info["position"], twin.core.state[:, twin.core.state_layout.slices["position"]])
    assert np.any(np.array(rewards) != 0.0)
    np.testing.assert_array_equal(env.core.state, state)
    assert [r.bit_generator.state for r in env.rngs] == rngs


_CHILD = """
import pickle, sys
import numpy as np
env, actions = pickle.loads(sys.stdin.buffer.read())
sys.stdout.buffer.write(pickle.dumps([env.step(a) for a in actions]))
"""


@pytest.mark.slow
def test_a_pickle_steps_the_same_in_a_fresh_process():
    # no compiled dispatcher or other process-local object travels in the pickle: a fresh
    # interpreter (its own numba dispatchers) continues the episodes exactly
    envs = [gym.make(env_id) for env_id in IDS] + [gym.make_vec("RadarAvoid2D-v0", num_envs=3, max_episode_steps=9)]
    for env in envs:
        env.reset(seed=4)
        for a in _actions(env.action_space, 5, 0):
            env.step(a)
        actions = _actions(env.action_space, 12, 1)
        blob = pickle.dumps((env, actions))
        expected = [env.step(a) for a in actions]
        child = subprocess.run([sys.executable, "-c", _CHILD], input=blob, capture_output=True, timeout=300)
        assert child.returncode == 0, child.stderr.decode()[-2000:]
        assert data_equivalence(pickle.loads(child.stdout), expected, exact=True)


# ------------------------------------------------------------------ 10. max_episode_steps
def _episode_length(env, cap: int = 20000) -> int:
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, np.float32)
    for k in range(1, cap + 1):
        _, _, term, trunc, _ = env.step(zero)
        assert not term
        if trunc:
            return k
    return cap + 1


@pytest.mark.parametrize("env_id", IDS)
def test_max_episode_steps_is_the_step_limit_of_make_and_make_vec(env_id):
    kw = dict(field="empty", start=(0.0, 0.0) + _z(env_id), goal=(1000.0, 0.0) + _z(env_id))
    assert _episode_length(gym.make(env_id, **kw)) == radar_avoid_gym.MAX_EPISODE_STEPS  # 100 s at dt 0.05
    for n in (3000, 1500):
        env = gym.make(env_id, max_episode_steps=n, **kw)
        assert env.unwrapped.max_episode_steps == n and env.spec.max_episode_steps == n
        assert _episode_length(env) == n
        assert gym.make(env.spec).unwrapped.max_episode_steps == n  # remade from its spec
        vec = gym.make_vec(env_id, num_envs=2, max_episode_steps=n, **kw)
        assert vec.max_episode_steps == n
        sync = gym.make_vec(env_id, num_envs=2, vectorization_mode="sync", max_episode_steps=n, **kw)
        assert [e.unwrapped.max_episode_steps for e in sync.envs] == [n, n]
    # no explicit limit: the flight-time one, which follows dt (and the presets' 100 s)
    assert gym.make(env_id, dt=0.01, **kw).unwrapped.max_episode_steps == 10000
    assert gym.make(env_id, max_episode_steps=-1, **kw).unwrapped.max_episode_steps == 2000  # -1: no TimeLimit
    assert gym.make(env_id, max_flight_time=math.inf, **kw).unwrapped.max_episode_steps is None
    assert gym.make_vec(env_id, num_envs=2, dt=0.01, **kw).max_episode_steps == 10000


@pytest.mark.parametrize("bad", [True, 0, -5, 3000.0, "3000"])
def test_bad_max_episode_steps_is_refused(bad):
    with pytest.raises(ValueError, match="max_episode_steps"):
        gym.make("RadarAvoid2D-v0", field="empty", max_episode_steps=bad)
    with pytest.raises(ValueError, match="max_episode_steps"):
        gym.make_vec("RadarAvoid2D-v0", num_envs=2, field="empty", max_episode_steps=bad)


# ------------------------------------------------------------------ 13. bounded allocations
def _peak_mib(fn) -> tuple[float, str]:
    """(peak traced MiB, message) of ``fn()``, which must raise ``ValueError``."""
    tracemalloc.start()
    try:
        with pytest.raises(ValueError) as err:
            fn()
        return tracemalloc.get_traced_memory()[1] / 2**20, str(err.value)
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize(
    "field, options, what, names",
    [
        ("urban", {"block_size": 2.0, "street_width": 4.0}, "blocks", ("block_size", "street_width", "padding")),
        ("forest", {"density": 0.2}, "trees", ("density", "padding")),
        ("village", {"density": 0.02}, "obstacles|houses", ("density", "padding")),
        ("mixed", {"density": 5.0}, "obstacles", ("density", "padding")),
    ],
)
def test_obstacle_counts_are_bounded_before_anything_is_allocated(field, options, what, names):
    dim = 2 if field in ("urban", "forest") else 3
    z = (5.0,) if dim == 3 else ()
    far = (MAX_EXTENT, MAX_EXTENT - 100.0) + z  # inside the extent cap, a huge region
    peak, msg = _peak_mib(
        lambda: generate_field(field, dim, np.random.default_rng(0), start=(0.0, 0.0) + z, goal=far, **options)
    )
    assert peak < 8.0, peak
    assert f"at most {MAX_OBSTACLES}" in msg and any(w in msg for w in what.split("|")), msg
    assert all(n in msg for n in names) and "start and goal" in msg, msg
    peak, msg = _peak_mib(lambda: gym.make(f"RadarAvoid{dim}D-v0", field=field, goal=far, **options))
    assert peak < 8.0 and f"at most {MAX_OBSTACLES}" in msg, (peak, msg)


@pytest.mark.slow
def test_a_field_near_the_obstacle_cap_is_cheap():
    # packed rows, no Python object per block: ~0.9 million urban blocks in about a second
    f = generate_field(
        "urban",
        3,
        np.random.default_rng(0),
        block_size=2.0,
        street_width=4.0,
        fill=1.0,
        start=(0.0, 0.0, 5.0),
        goal=(5600.0, 5600.0, 5.0),
        padding=0.0,
    )
    world = f.world()
    assert 0.8 * MAX_OBSTACLES < world.n_obstacles <= MAX_OBSTACLES
    # a street crossing, 2 m from the four block corners around it; inside a block
    np.testing.assert_allclose(world.clearance(np.array([[6.0, 6.0, 5.0], [3.0, 3.0, 5.0]])), [2 * math.sqrt(2), -1.0])


def test_num_envs_is_capped_in_make_vec_and_the_sb3_adapter():
    pytest.importorskip("stable_baselines3")
    from radar_avoid_gym.sb3 import RadarAvoidSB3VecEnv, make_sb3_vec_env

    for n in (MAX_NUM_ENVS + 1, 10**9, 0, True, 2.0):
        for mode in (None, "vector_entry_point"):
            with pytest.raises(ValueError, match=rf"num_envs must be an integer in \[1, {MAX_NUM_ENVS}\]"):
                gym.make_vec("RadarAvoid2D-v0", num_envs=n, vectorization_mode=mode)
        with pytest.raises(ValueError, match=rf"num_envs must be an integer in \[1, {MAX_NUM_ENVS}\]"):
            RadarAvoidSB3VecEnv("RadarAvoid2D-v0", num_envs=n)
        with pytest.raises(ValueError, match=rf"n_envs must be an integer in \[1, {MAX_NUM_ENVS}\]"):
            make_sb3_vec_env("RadarAvoid2D-v0", n_envs=n)
    peak, msg = _peak_mib(lambda: gym.make_vec("RadarAvoid2D-v0", num_envs=10**9))
    assert peak < 8.0, peak


# ------------------------------------------------------------------ 16. actions near DBL_MAX
BIG = 1.797e308


def _huge_actions(dim: int) -> list[tuple[list, list, bool]]:
    """(action, the unit-box action it must act like, action_invalid)."""
    out = [
        ([BIG] * dim, [1.0] * dim, False),
        ([1e308] * dim, [1.0] * dim, False),
        ([-BIG, BIG] + [0.0] * (dim - 2), [-1.0, 1.0] + [0.0] * (dim - 2), False),
        ([BIG, -BIG] + [BIG] * (dim - 2), [1.0, -1.0] + [1.0] * (dim - 2), False),  # (not into the ground)
        ([np.finfo(float).max, 0.0] + [0.0] * (dim - 2), [1.0, 0.0] + [0.0] * (dim - 2), False),
        ([np.inf] * dim, [0.0] * dim, True),
        ([-np.inf, BIG] + [0.0] * (dim - 2), [0.0] * dim, True),
        ([np.nan] + [BIG] * (dim - 1), [0.0] * dim, True),
    ]
    return out


@pytest.mark.slow
@pytest.mark.parametrize("env_id", IDS)
def test_actions_near_dbl_max_saturate_single_env(env_id):
    dim = _dim(env_id)
    kw = dict(field="empty", disable_env_checker=True)
    for action, like, invalid in _huge_actions(dim):
        env, ref = gym.make(env_id, **kw).unwrapped, gym.make(env_id, **kw).unwrapped
        env.reset(seed=0)
        ref.reset(seed=0)
        for _ in range(300):
            out = env.step(np.array(action))
            expected = ref.step(np.array(like))
            assert out[4]["action_invalid"] is invalid, action
            expected[4]["action_invalid"] = invalid
            assert data_equivalence(out, expected, exact=True), action
        v = env.core.velocity[0]
        if not invalid:  # v_max along the action's direction
            assert np.linalg.norm(v) == pytest.approx(env.config.vehicle.v_max, rel=1e-6), action
            np.testing.assert_allclose(v / np.linalg.norm(v), np.array(like) / np.linalg.norm(like), atol=1e-12)
        else:  # the zero command from rest: hover
            np.testing.assert_array_equal(v, 0.0)


@pytest.mark.parametrize("env_id", IDS)
def test_actions_near_dbl_max_saturate_vector_env(env_id):
    cases = _huge_actions(_dim(env_id))
    n = len(cases)
    env = VECTOR[env_id](num_envs=n, field="empty")
    ref = VECTOR[env_id](num_envs=n, field="empty")
    env.reset(seed=0)
    ref.reset(seed=0)
    actions = np.array([c[0] for c in cases])
    like = np.array([c[1] for c in cases])
    invalid = np.array([c[2] for c in cases])
    for _ in range(300):
        obs, reward, term, trunc, info = env.step(actions)
        r_obs, r_reward, r_term, r_trunc, r_info = ref.step(like)
        np.testing.assert_array_equal(obs, r_obs)
        np.testing.assert_array_equal(reward, r_reward)
        np.testing.assert_array_equal(info["position"], r_info["position"])
        np.testing.assert_array_equal(info["action_invalid"], invalid)
    speed = np.linalg.norm(env.core.velocity, axis=1)
    np.testing.assert_allclose(speed[~invalid], env.config.vehicle.v_max, rtol=1e-6)
    np.testing.assert_array_equal(speed[invalid], 0.0)


# ------------------------------------------------------------------ silent accepts
@pytest.mark.parametrize("point", [[True, False, 10.0], [1.0, np.True_, 10.0], [False, 2, 10]])
def test_3d_endpoints_refuse_bools_like_2d(point):
    for name in ("start", "goal"):
        with pytest.raises(ValueError, match=f"{name} must be 3 finite real coordinates"):
            gym.make("RadarAvoid3D-v0", field="empty", **{name: point})
        with pytest.raises(ValueError, match=f"{name} must be 3 finite real coordinates"):
            generate_field("empty", 3, np.random.default_rng(0), **{name: point})
    with pytest.raises(ValueError, match="start must be 2 finite real coordinates"):
        gym.make("RadarAvoid2D-v0", field="empty", start=[True, 3.0])


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("seed", [True, False, np.True_, -1, 1.5, "0", [0]])
def test_reset_refuses_seeds_that_are_not_non_negative_integers(env_id, seed):
    env = gym.make(env_id, field="empty")
    with pytest.raises(ValueError, match="seed must be None or an integer >= 0"):
        env.reset(seed=seed)
    vec = VECTOR[env_id](num_envs=2, field="empty")
    with pytest.raises(ValueError, match="seed must be None, an int >= 0"):
        vec.reset(seed=seed)


@pytest.mark.parametrize("env_id", IDS)
def test_numpy_integer_seeds_are_the_python_ones(env_id):
    a, b = gym.make(env_id), gym.make(env_id)
    assert data_equivalence(a.reset(seed=np.int64(7)), b.reset(seed=7), exact=True)
    va, vb = VECTOR[env_id](num_envs=2), VECTOR[env_id](num_envs=2)
    assert data_equivalence(va.reset(seed=np.int64(7)), vb.reset(seed=7), exact=True)


def test_a_preset_field_options_do_not_leak_into_another_field():
    env = gym.make("RadarAvoid2D-v0", scenario="paper-fig5", field="wall")
    u = env.unwrapped
    assert u.field_source.name == "wall" and u.field_source.options == {}
    assert u.config.vehicle.dt == 0.01  # the preset's configuration stays ...
    np.testing.assert_array_equal(u.field_source.start, [0.0, 35.0])  # ... and so do its endpoints
    env.reset(seed=0)
    env.step(env.action_space.sample())
    vec = RadarAvoid2DVectorEnv(num_envs=2, scenario="paper-fig5", field="empty", padding=30.0)
    assert vec.field_source.options == {"padding": 30.0}
    # the same field keeps the preset's options; options for the chosen field are checked against it
    same = gym.make("RadarAvoid2D-v0", scenario="paper-fig5", field="forest").unwrapped
    assert same.field_source.options == {"tree_radius": 0.0, "density": 0.01}
    with pytest.raises(ValueError, match="unknown option.*'density'.*'wall'"):
        gym.make("RadarAvoid2D-v0", scenario="paper-fig5", field="wall", density=0.02)
    with pytest.raises(ValueError, match="fixed world takes none"):
        gym.make("RadarAvoid2D-v0", scenario="paper-fig7", density=0.02)
    env3 = gym.make("RadarAvoid3D-v0", scenario="paper-fig8", field="village")
    assert env3.unwrapped.field_source.options == {}


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"field": "forest", "jitter": np.True_}, "jitter"),
        ({"field": "wall", "n_gaps": True}, "n_gaps"),
        ({"field": "urban", "fill": True}, "fill"),
        ({"field": "forest", "density": float("nan")}, "density"),
        ({"field": "forest", "padding": 1e300}, "padding"),
        ({"dt": np.True_}, "dt"),
        ({"max_flight_time": True}, "max_flight_time"),
        ({"radar_bins": True}, "radar_bins"),
        ({"goal_radius": 1e300}, "goal_radius"),
        ({"field": True}, "field"),
        ({"scenario": True}, "scenario"),
    ],
)
def test_other_arguments_refuse_bools_nan_and_huge_values(kwargs, name):
    with pytest.raises(ValueError, match=name):
        gym.make("RadarAvoid2D-v0", **kwargs)
    with pytest.raises(ValueError, match=name):
        RadarAvoid2DVectorEnv(num_envs=2, **kwargs)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"y": True}, "y"),
        ({"x_min": np.True_}, "x_min"),
        ({"x_max": "75"}, "x_max"),
        ({"x_max": 1e300}, "x_max"),
        ({"y": -MAX_EXTENT * 2}, "y"),
        ({"thickness": float("nan")}, "thickness"),
    ],
)
def test_paper_wall_coordinates_are_real_and_inside_the_extent_cap(kwargs, name):
    from radar_avoid_gym.scenarios import paper_wall

    with pytest.raises(ValueError, match=f"paper_wall {name} must"):
        paper_wall(**kwargs)
