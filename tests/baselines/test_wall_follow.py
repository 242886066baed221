"""``wall_follow`` (not the paper's): registry, parameters, memory, batching, the forest at CI size,
and the compiled law (``baselines/kernels.py``) against its former numpy implementation
(``numpy_wall_follow``): commands, recurrent state and actions on many observations and states,
over sequences with episode resets, and in closed-loop flight.

Its study (fig. 7, the wall family) is tested in ``tests/test_wall_follow_study.py``.
"""

from __future__ import annotations

import zlib

import gymnasium as gym
import numpy as np
import pytest
from numpy_laws import perceive as numpy_perceive
from numpy_wall_follow import command as numpy_command
from numpy_wall_follow import predict as numpy_predict
from radar_avoid_gym.baselines import LAWS, laws_for, make_policy
from radar_avoid_gym.baselines import kernels as K
from radar_avoid_gym.baselines import wall_follow as wf

import radar_avoid_gym  # noqa: F401
from radar_avoid_gym.envs.setup import build_config
from radar_avoid_gym.evaluation import evaluate
from radar_avoid_gym.observation import ObservationLayout

ENV = "RadarAvoid2D-v0"
TOL = 1e-12
FLOAT32_ULP = 2.0**-23  # actions are below 1 in norm

#: parameter choices that change the arithmetic or the branches
PARAM_CASES = [
    {},
    {"direction": "left"},
    {"clearance": 0.5, "v_follow": 1.0, "gain": 3.0, "max_steer_deg": 30.0, "speed_floor": 1.0},
    {
        "direction": "left",
        "leave_margin_deg": 0.0,
        "orbit_gain": 2.5,
        "lookahead": 0.0,
        "rate_tau": 0.05,
        "min_follow": 0.0,
    },
    {"clearance": 2.0, "lookahead": 3.0, "rate_tau": 2.0, "min_follow": 5.0, "max_steer_deg": 90.0},
]
#: radar and perception options: (radar bins, law parameters)
READINGS = [
    (1, {}),
    (1, {"conservative_r_cr": True, "r_avoid": 0.5}),
    (3, {}),
    (4, {"bin_reading": "min_range", "r_avoid": 2.0}),
]


def _env(**kw):
    return gym.make(ENV, **kw)


def _law(bins: int = 1, **params) -> wf.WallFollow2DLaw:
    cfg = build_config(2, radar_bins=bins)
    size = ObservationLayout(2, bins, cfg.radar.range, cfg.vehicle.v_max).size
    obs_space, act_space = gym.spaces.Box(-1.0, 1.0, (size,)), gym.spaces.Box(-1.0, 1.0, (2,))
    return make_policy("wall_follow", observation_space=obs_space, action_space=act_space, config=cfg, **params)


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    u = rng.normal(size=(n, 2))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def _observations(law: wf.WallFollow2DLaw, n: int, rng: np.random.Generator, garbage: bool = False) -> np.ndarray:
    """Observations (n, size) float32 as the env builds them: nothing in sight, ranges about the
    following range, within the return memory, beyond it and below half the clearance; moving,
    slow and at rest; goals on either side; with ``garbage`` a few NaN and infinite entries."""
    lay, cfg = law.layout, law.config
    r_max, v_max, r_f = cfg.radar.range, cfg.vehicle.v_max, law.r_follow
    kind = rng.integers(0, 5, (n, lay.bins))
    ranges = np.select(
        [kind == 0, kind == 1, kind == 2, kind == 3],
        [
            np.full((n, lay.bins), r_max),
            r_f * rng.uniform(0.7, 1.3, (n, lay.bins)),
            rng.uniform(0.0, 0.6 * law.clearance, (n, lay.bins)),
            rng.uniform(r_f, 2.2 * r_f, (n, lay.bins)),
        ],
        rng.uniform(0.0, r_max, (n, lay.bins)),
    )
    ranges[rng.random(n) < 0.25] = r_max  # nothing in sight: the orbit
    axis = _unit(rng, n)
    vel = axis * rng.uniform(0.0, v_max, (n, 1))
    turned = rng.random(n) < 0.3
    vel[turned] = _unit(rng, int(turned.sum())) * rng.uniform(0.0, v_max, (int(turned.sum()), 1))
    vel[rng.random(n) < 0.1] = 0.0
    pos = rng.uniform(-50.0, 50.0, (n, 2))
    goal = pos + _unit(rng, n) * rng.uniform(0.0, 150.0, (n, 1))
    at_goal = rng.random(n) < 0.03
    goal[at_goal] = pos[at_goal]
    obs = lay.build(ranges, axis, vel, pos, goal)
    if garbage:
        bad = rng.choice(n, size=max(4, n // 20), replace=False)
        obs[bad, rng.integers(0, lay.size, len(bad))] = rng.choice([np.nan, np.inf, -np.inf], len(bad))
    return obs


def _states(law: wf.WallFollow2DLaw, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Recurrent states (n, 10) around every switch: either mode, time in FOLLOW about
    ``min_follow``, returns inside and outside the memory, previous ranges close to the current
    one (a smooth rate) or not."""
    n, r_f = len(obs), law.r_follow
    r0 = numpy_perceive(law, obs).r0
    st = np.zeros((n, wf.WallFollow2DLaw.state_size))
    st[:, 0] = rng.integers(0, 2, n).astype(float)
    st[:, 1] = rng.uniform(0.0, 2.0 * law.min_follow + 0.1, n)
    st[:, 2:4] = rng.uniform(-2.5 * r_f, 2.5 * r_f, (n, 2))
    st[:, 4:6] = rng.uniform(-3.0, 3.0, (n, 2))
    st[:, 6] = rng.integers(0, 2, n).astype(float)
    st[:, 7] = np.where(rng.random(n) < 0.7, r0 + rng.normal(0.0, 0.05, n), rng.uniform(0.0, 10.0, n))
    st[:, 8] = rng.normal(0.0, 2.0, n)
    st[:, 9] = rng.integers(0, 2, n).astype(float)
    return st


def _case_id(params: dict) -> str:
    return ",".join(f"{k}={v}" for k, v in params.items()) or "default"


def test_registered_as_a_2d_variant_outside_the_paper_suite():
    info = LAWS["wall_follow"]
    assert not info.paper and info.dims == (2,) and "NOT the paper's" in info.summary
    assert "wall_follow" not in laws_for(2)  # the bench's default suite lists the paper's laws only
    assert "wall_follow" in laws_for(2, include_variants=True)
    with pytest.raises(ValueError, match="not 3D"):
        make_policy("wall_follow", gym.make("RadarAvoid3D-v0"))
    p = make_policy("wall_follow", _env())
    assert p.clearance == 1.0 and p.turn_direction == "right" and p.v_follow == pytest.approx(2.4)
    assert p.r_follow == pytest.approx(1.0 / np.sin(np.radians(20.0)))  # the range of a parallel wall 1 m away


@pytest.mark.parametrize(
    "name,value",
    [
        ("clearance", 0.0),
        ("clearance", 5.0),
        ("clearance", float("nan")),
        ("clearance", True),
        ("v_follow", 0.0),
        ("v_follow", 3.5),
        ("gain", -1.0),
        ("gain", 11.0),
        ("max_steer_deg", 0.0),
        ("max_steer_deg", 91.0),
        ("leave_margin_deg", -1.0),
        ("leave_margin_deg", 45.0),
        ("orbit_gain", 0.0),
        ("lookahead", -0.5),
        ("rate_tau", 0.01),
        ("min_follow", 101.0),
        ("speed_floor", 0.0),
        ("speed_floor", 1.5),
        ("direction", "up"),
        ("clearance", "1"),
    ],
)
def test_bad_parameters_raise_naming_the_parameter_and_its_range(name, value):
    with pytest.raises(ValueError, match=name) as err:
        make_policy("wall_follow", _env(), **{name: value})
    if name != "direction":
        assert "[" in str(err.value) or "(" in str(err.value)  # the allowed interval


def test_memory_resets_at_episode_start():
    env = _env(scenario="paper-fig7")
    law = make_policy("wall_follow", env)
    obs, _ = env.reset(seed=0)
    first = obs
    state = None
    for _ in range(2400):  # 24 s: at the wall, following it
        a, state = law.predict(obs, state=state)
        obs, *_ = env.step(a)
    assert state[0, 0] == wf.FOLLOW and state[0, 6] == 1.0  # following, with a remembered return
    fresh_a, fresh_state = make_policy("wall_follow", env).predict(first)
    a, reset_state = law.predict(first, state=state, episode_start=np.array([True]))
    np.testing.assert_array_equal(a, fresh_a)
    np.testing.assert_array_equal(reset_state, fresh_state)
    assert reset_state[0, 0] == wf.GOAL


@pytest.mark.slow
def test_batched_decisions_equal_per_row_decisions_on_real_episodes():
    seeds = (0, 1, 2)
    envs = [_env(scenario="paper-fig6") for _ in seeds]
    obs = np.stack([e.reset(seed=s)[0] for e, s in zip(envs, seeds)])
    batch, row = make_policy("wall_follow", envs[0]), make_policy("wall_follow", envs[0])
    b_state, r_states = None, [None] * len(seeds)
    follows = 0
    for t in range(1500):
        starts = np.array([t == 700 and i == 1 for i in range(len(seeds))])
        a_b, b_state = batch.predict(obs, state=b_state, episode_start=starts if starts.any() else None)
        for i in range(len(seeds)):
            a_i, r_states[i] = row.predict(
                obs[i], state=r_states[i], episode_start=starts[i : i + 1] if starts.any() else None
            )
            np.testing.assert_array_equal(a_i, a_b[i])
            np.testing.assert_array_equal(r_states[i][0], b_state[i])
        follows += int((b_state[:, 0] == wf.FOLLOW).sum())
        obs = np.stack([e.step(a)[0] for e, a in zip(envs, a_b)])
    assert follows > 50  # the comparison covered the FOLLOW mode


def test_the_law_module_imports_only_the_baselines():
    import ast
    from pathlib import Path

    tree = ast.parse(Path(wf.__file__).read_text(encoding="utf-8"))
    siblings = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert node.level <= 1 and not (node.module or "").startswith("radar_avoid_gym"), node.module
            if node.level == 1:
                siblings.add(node.module)
        elif isinstance(node, ast.Import):
            assert not any(a.name.startswith("radar_avoid_gym") for a in node.names)
    assert "policy" in siblings  # only modules of the baselines: nothing of the study, the evaluation or the figures
    assert not hasattr(wf, "wall_family") and not hasattr(wf, "run_study")


@pytest.mark.slow
def test_forest_of_figs_5_6_no_collision():
    rows = evaluate("wall_follow", ENV, {"scenario": "paper-fig6"}, seeds=[0, 1, 2], num_envs=3)
    assert all(r.success and not r.collision for r in rows)


# ---------------------------------------------------------------------------- compiled = numpy
def test_the_law_is_compiled():
    law = _law()
    assert wf.WallFollow2DLaw.law_kernel == K.WALL_FOLLOW_2D and law._kernel_args()[0]
    assert (wf.GOAL, wf.FOLLOW) == (K.GOAL, K.FOLLOW) == (0.0, 1.0)
    assert len(wf.STATE_COLUMNS) == law.state_size == 10


@pytest.mark.parametrize("bins,reading", READINGS, ids=[f"bins{b}-{_case_id(r)}" for b, r in READINGS])
@pytest.mark.parametrize("params", PARAM_CASES, ids=[_case_id(p) for p in PARAM_CASES])
def test_compiled_law_equals_the_numpy_law_on_random_states(params, bins, reading):
    law = _law(bins, **params, **reading)
    rng = np.random.default_rng(zlib.crc32(f"{_case_id(params)}-{bins}-{_case_id(reading)}".encode()))
    obs = _observations(law, 600, rng)
    st = _states(law, obs, rng)
    before = st.copy()
    # the command on the same perception and state
    p = law.perceive(obs)
    v, st_new = law._command(p, st, np.zeros((len(obs), 0)))
    v_ref, st_ref = numpy_command(law, numpy_perceive(law, obs), st, np.zeros((len(obs), 0)))
    np.testing.assert_array_equal(st, before)  # neither modifies its input
    np.testing.assert_allclose(v, v_ref, rtol=TOL, atol=TOL)
    np.testing.assert_allclose(st_new, st_ref, rtol=TOL, atol=TOL)
    # predict from the same state
    a, state = law.predict(obs, state=st)
    a_ref, ref_state, _ = numpy_predict(law, obs, state=st)
    assert a.dtype == np.float32 and a.shape == (len(obs), 2)
    np.testing.assert_allclose(a, a_ref, rtol=0.0, atol=2 * FLOAT32_ULP)
    np.testing.assert_allclose(state, ref_state, rtol=TOL, atol=TOL)
    np.testing.assert_array_equal(st, before)
    # every branch was taken: enter, leave, follow, orbit, the return seen and forgotten
    follow, seen, has = st_ref[:, 0] == wf.FOLLOW, p.detected, st_ref[:, 6] == 1.0
    assert (follow & ~seen & has).any() and (follow & seen).any() and (st_ref[:, 0] == wf.GOAL).any()
    assert ((before[:, 0] == wf.GOAL) & follow).any() and ((before[:, 0] == wf.FOLLOW) & ~follow).any()
    assert ((before[:, 6] == 1.0) & ~has).any() and (st_ref[:, 8] != 0.0).any()


@pytest.mark.parametrize("bins,reading", READINGS[:3], ids=[f"bins{b}-{_case_id(r)}" for b, r in READINGS[:3]])
@pytest.mark.parametrize("params", PARAM_CASES[:4], ids=[_case_id(p) for p in PARAM_CASES[:4]])
def test_compiled_law_equals_the_numpy_law_over_a_sequence(params, bins, reading):
    law = _law(bins, **params, **reading)
    rng = np.random.default_rng(zlib.crc32(f"seq-{_case_id(params)}-{bins}-{_case_id(reading)}".encode()))
    n = 200
    state = ref_state = None
    for t in range(10):
        obs = _observations(law, n, rng)
        start = None
        if t == 4:
            start = rng.random(n) < 0.3
        elif t == 7:
            start = np.array([True])  # one flag for the whole batch
        a, state = law.predict(obs, state=state, episode_start=start)
        a_ref, ref_state, _ = numpy_predict(law, obs, state=ref_state, episode_start=start)
        np.testing.assert_allclose(a, a_ref, rtol=0.0, atol=2 * FLOAT32_ULP)
        assert np.mean(a == a_ref) > 0.99
        np.testing.assert_allclose(state, ref_state, rtol=TOL, atol=TOL)
        if t == 7:  # every row restarted: as from the initial state
            np.testing.assert_array_equal(state, _law(bins, **params, **reading).predict(obs)[1])
    assert (state[:, 0] == wf.FOLLOW).any()


@pytest.mark.parametrize("bins", [1, 3])
def test_compiled_law_maps_garbage_like_the_numpy_law(bins):
    law = _law(bins)
    rng = np.random.default_rng(99 + bins)
    obs = _observations(law, 400, rng, garbage=True)
    st = _states(law, np.nan_to_num(obs), rng)
    st[rng.choice(len(st), 10, replace=False), rng.integers(0, 10, 10)] = np.nan  # a corrupted state too
    with np.errstate(invalid="ignore", over="ignore"):
        a, state = law.predict(obs, state=st)
        a_ref, ref_state, v_ref = numpy_predict(law, obs, state=st)
    assert not np.all(np.isfinite(v_ref))  # some commands were NaN or infinite ...
    assert np.all(np.isfinite(a)) and np.all(np.linalg.norm(a.astype(float), axis=1) <= 1.0)  # ... no action is
    np.testing.assert_allclose(a, a_ref, rtol=0.0, atol=2 * FLOAT32_ULP)
    np.testing.assert_allclose(state, ref_state, rtol=TOL, atol=TOL, equal_nan=True)


@pytest.mark.parametrize(
    "scenario,kw,steps",
    [
        ("paper-fig7", {}, 2600),
        ("paper-fig6", {"direction": "left", "clearance": 0.7}, 1500),
    ],
)
def test_closed_loop_flight_equals_the_numpy_law(scenario, kw, steps):
    """Fly the compiled law in a batch of envs and feed every observation to the numpy law too:
    the same actions and recurrent state at every step, through GOAL, FOLLOW and the orbit; an
    episode that ends, and one env midway, restarts (``episode_start``)."""
    envs = [_env(scenario=scenario, max_episode_steps=steps) for _ in range(3)]
    law = make_policy("wall_follow", envs[0], **kw)
    obs = np.stack([e.reset(seed=s)[0] for s, e in enumerate(envs)])
    start = np.zeros(len(envs), dtype=bool)
    state = ref_state = None
    modes, orbits, restarts = set(), 0, 0
    for t in range(steps):
        if t == steps // 2:
            obs[1], start[1] = envs[1].reset(seed=10)[0], True
        a, state = law.predict(obs, state=state, episode_start=start)
        a_ref, ref_state, _ = numpy_predict(law, obs, state=ref_state, episode_start=start)
        np.testing.assert_allclose(a, a_ref, rtol=0.0, atol=2 * FLOAT32_ULP)
        np.testing.assert_allclose(state, ref_state, rtol=TOL, atol=TOL)
        modes |= set(state[:, 0].tolist())
        orbits += int(((state[:, 0] == wf.FOLLOW) & (state[:, 9] == 0.0) & (state[:, 6] == 1.0)).sum())
        restarts += int(start.sum())
        for i, (e, a_i) in enumerate(zip(envs, a)):
            obs[i], _, terminated, truncated, _ = e.step(a_i)
            start[i] = terminated or truncated
            if start[i]:
                obs[i] = e.reset(seed=100 + t)[0]
    assert modes == {wf.GOAL, wf.FOLLOW} and restarts >= 1
    if scenario == "paper-fig6":
        assert orbits > 0  # the forest's trunks are rounded on the remembered return


def test_changed_parameters_take_effect():
    law, fresh = _law(), _law(gain=3.0, lookahead=0.0)
    rng = np.random.default_rng(1)
    obs = _observations(law, 300, rng)
    st = _states(law, obs, rng)
    before = law.predict(obs, state=st)[0]
    law.gain, law.lookahead = 3.0, 0.0
    np.testing.assert_array_equal(law.predict(obs, state=st)[0], fresh.predict(obs, state=st)[0])
    assert not np.array_equal(before, fresh.predict(obs, state=st)[0])
