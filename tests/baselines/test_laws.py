"""The scripted laws: registry, construction, the predict contract, and behaviour on simple scenes."""

from __future__ import annotations

import inspect

import gymnasium as gym
import numpy as np
import pytest

import radar_avoid_gym  # noqa: F401
from radar_avoid_gym.baselines import LAWS, ReactivePolicy, env_config, laws_for, make_policy
from radar_avoid_gym.envs.setup import build_config
from radar_avoid_gym.evaluation import rollout
from radar_avoid_gym.geometry.primitives import Box, Circle, Cylinder
from radar_avoid_gym.geometry.world import World

ENV = {2: "RadarAvoid2D-v0", 3: "RadarAvoid3D-v0"}
CASES = [(name, dim) for name, info in LAWS.items() for dim in info.dims]


def _env(dim, **kw):
    return gym.make(ENV[dim], **kw)


def _random_observations(policy: ReactivePolicy, n: int, rng: np.random.Generator) -> np.ndarray:
    """Plausible observations: unit axes and goal directions, |v| <= v_max, some bins detecting."""
    lay, d = policy.layout, policy.dim
    cfg = policy.config

    def unit(k):
        u = rng.normal(size=(k, d))
        return u / np.linalg.norm(u, axis=1, keepdims=True)

    ranges = np.where(rng.random((n, lay.bins)) < 0.7, rng.uniform(0, cfg.radar.range, (n, lay.bins)), cfg.radar.range)
    vel = unit(n) * rng.uniform(0, cfg.vehicle.v_max, (n, 1))
    vel[: n // 4] *= 0.01  # some near hover
    pos = rng.uniform(-50, 50, (n, d))
    if d == 3:
        pos[:, 2] = rng.uniform(0, 60, n)
    goal = pos + unit(n) * rng.uniform(0.1, 150, (n, 1))
    return lay.build(ranges, unit(n), vel, pos, goal)


def test_registry_lists_the_paper_laws():
    assert set(laws_for(2)) == {"nominal", "basic", "random", "turn", "safe"}
    assert set(laws_for(3)) == {"nominal", "basic", "random", "turn", "perpendicular", "climb", "combined"}
    assert set(laws_for(2, include_reference=False)) == {"random", "turn", "safe"}
    for name, info in LAWS.items():
        assert info.name == name and info.summary
        for dim, cls in info.classes.items():
            assert issubclass(cls, ReactivePolicy) and dim in cls.dims


@pytest.mark.parametrize("name,dim", CASES)
def test_docstrings_name_the_equations(name, dim):
    doc = inspect.getdoc(LAWS[name].classes[dim])
    assert f"``{name}``" in doc
    assert "eq" in doc  # names its equations
    assert "Errata followed" in doc  # and the errata of docs/paper.md it follows
    if name not in ("nominal",):
        assert "eqs. 6-8" in doc or "eq. 6" in doc


def test_make_policy_from_env_and_from_spaces():
    env = _env(2)
    p = make_policy("turn", env, gamma_deg=60, direction="left", seed=1)
    assert p.gamma_deg == 60 and p.turn_direction == "left" and p.dim == 2
    cfg = env_config(env)
    q = make_policy("turn", observation_space=env.observation_space, action_space=env.action_space, config=cfg)
    assert q.params["gamma_deg"] == 90.0 and q.params["direction"] == "right"
    assert q.params["v_mag"] == pytest.approx(0.95 * cfg.vehicle.v_max)
    with pytest.raises(ValueError, match="unknown law"):
        make_policy("nope", env)
    with pytest.raises(ValueError, match="not 2D"):
        make_policy("climb", env)
    with pytest.raises(TypeError):
        make_policy("turn", env, gama_deg=30)
    with pytest.raises(ValueError, match="v_mag"):
        make_policy("random", env, v_mag=3.0)  # the paper: v_mag < v_max
    with pytest.raises(ValueError, match="direction"):
        make_policy("turn", env, direction="up")
    with pytest.raises(ValueError):
        make_policy("turn")


def test_make_policy_for_a_vector_env():
    venv = gym.make_vec(ENV[2], num_envs=2, vectorization_mode="sync")
    p = make_policy("random", venv, seed=0)
    obs, _ = venv.reset(seed=0)
    a, s = p.predict(obs)
    assert a.shape == (2, 2) and s is None
    venv.close()


def test_defaults_follow_the_paper():
    cfg3 = build_config(3)
    env3 = _env(3)
    perp = make_policy("perpendicular", env3)
    assert perp.gamma_deg == 40.0 and perp.turn_direction == "ccw"
    rnd = make_policy("random", env3)
    assert rnd.v_min == 0.1 and rnd.v_mag < cfg3.vehicle.v_max
    assert rnd.r_avoid == 1.0
    assert make_policy("turn", env3).apply == "modification" and make_policy("turn", _env(2)).apply == "k_avoid"
    assert make_policy("combined", env3).params["apply"] == "k_avoid"
    assert make_policy("safe", _env(2)).evade_distance == 4.0


@pytest.mark.parametrize("name,dim", CASES)
def test_never_commands_a_speed_above_v_max(name, dim):
    env = _env(dim)
    p = make_policy(name, env, seed=0)
    obs = _random_observations(p, 3000, np.random.default_rng(1))
    a, state = p.predict(obs)
    assert a.dtype == np.float32 and a.shape == (3000, dim)
    assert np.all(np.linalg.norm(a.astype(np.float64), axis=1) <= 1.0)
    assert env.action_space.contains(a[0])
    for _ in range(3):  # stateful laws through their phases
        a, state = p.predict(obs, state=state)
        assert np.all(np.linalg.norm(a.astype(np.float64), axis=1) <= 1.0)
    # garbage in, bounded out
    bad = np.full((2, p.layout.size), np.nan, dtype=np.float32)
    a, _ = p.predict(bad)
    assert np.all(np.isfinite(a)) and np.all(np.linalg.norm(a, axis=1) <= 1.0)


@pytest.mark.parametrize("name,dim", CASES)
def test_batched_predict_equals_per_observation_predict(name, dim):
    env = _env(dim)
    batch_policy = make_policy(name, env, seed=7)
    row_policy = make_policy(name, env, seed=7)
    rng = np.random.default_rng(2)
    n = 64
    seq = [_random_observations(batch_policy, n, rng) for _ in range(6)]
    starts = np.zeros(n, dtype=bool)
    starts[::5] = True
    state = None
    batch_actions = []
    for t, obs in enumerate(seq):
        a, state = batch_policy.predict(obs, state=state, episode_start=starts if t == 3 else None)
        batch_actions.append(a)
    states = [None] * n
    for t, obs in enumerate(seq):
        for i in range(n):
            start = np.array([starts[i]]) if t == 3 else None
            a, states[i] = row_policy.predict(obs[i], state=states[i], episode_start=start)
            assert a.shape == (dim,)
            np.testing.assert_array_equal(a, batch_actions[t][i])


def test_random_law_is_seeded():
    env = _env(2)
    obs = _random_observations(make_policy("random", env), 200, np.random.default_rng(0))
    a1 = make_policy("random", env, seed=3).predict(obs)[0]
    a2 = make_policy("random", env, seed=3).predict(obs)[0]
    a3 = make_policy("random", env, seed=4).predict(obs)[0]
    np.testing.assert_array_equal(a1, a2)
    assert not np.array_equal(a1, a3)
    p = make_policy("random", env, seed=3)
    p.predict(obs)
    p.reset(seed=3)
    np.testing.assert_array_equal(p.predict(obs)[0], a1)


def test_nominal_is_the_tracking_law():
    env = _env(2, field="empty", start=(0.0, 0.0), goal=(0.3, 0.4), goal_radius=0.1)
    p = make_policy("nominal", env)
    obs, _ = env.reset(seed=0)
    a, _ = p.predict(obs)
    # v_cmd = (x_f - x) / tau_x = (1.2, 1.6) m/s, below v_max: action = v_cmd / v_max
    np.testing.assert_allclose(a, np.array([1.2, 1.6]) / 3.0, atol=1e-5)


def test_turn_acts_to_the_right_and_random_kicks_only_when_slow():
    env = _env(2)
    cfg = env_config(env)
    lay = make_policy("turn", env).layout
    # heading north at 2 m/s, obstacle 1.2 m ahead, goal straight ahead
    obs = lay.build(
        np.array([[1.2]]), np.array([[0.0, 1.0]]), np.array([[0.0, 2.0]]), np.zeros((1, 2)), np.array([[0.0, 50.0]])
    )
    turn = make_policy("turn", env)
    a, _ = turn.predict(obs[0])
    assert a[0] > 0.5  # pushed east = right of north
    left = make_policy("turn", env, direction="left")
    assert left.predict(obs[0])[0][0] < -0.5
    basic = make_policy("basic", env).predict(obs[0])[0]
    np.testing.assert_allclose(basic, 0.0, atol=1e-6)  # k = 1: the component toward the obstacle is removed
    rnd = make_policy("random", env, seed=0)
    np.testing.assert_allclose(rnd.predict(obs[0])[0], basic, atol=1e-6)  # fast: no kick
    slow = lay.build(
        np.array([[1.2]]), np.array([[0.0, 1.0]]), np.array([[0.0, 0.05]]), np.zeros((1, 2)), np.array([[0.0, 50.0]])
    )
    kick = rnd.predict(slow[0])[0] - make_policy("basic", env).predict(slow[0])[0]
    assert np.linalg.norm(kick * cfg.vehicle.v_max) == pytest.approx(rnd.v_mag, rel=1e-4)


def _single_obstacle(dim, shape, start, goal, **kw):
    world = World(dim, [shape])
    return _env(dim, field=world, start=start, goal=goal, **kw)


def _fly(name, env, seed=0, **params):
    p = make_policy(name, env, seed=seed, **params)
    row, traj = rollout(p, env, seed, record=True)
    return row, traj


@pytest.mark.parametrize("name", ["turn", "safe"])
def test_2d_laws_pass_a_tree_met_head_on(name):
    env = _single_obstacle(2, Circle((12.0, 0.0), 0.5), (0.0, 0.0), (25.0, 0.0), max_episode_steps=600)
    row, traj = _fly(name, env)
    assert row.success and not row.collision
    at_tree = traj.positions[np.argmin(np.abs(traj.positions[:, 0] - 12.0))]
    assert at_tree[1] < -0.5  # went round on the right (south, when flying east)


def test_nominal_hits_the_tree_and_basic_stalls():
    env = _single_obstacle(2, Circle((12.0, 0.0), 0.5), (0.0, 0.0), (25.0, 0.0), max_episode_steps=300)
    assert _fly("nominal", env)[0].collision
    row = _fly("basic", env)[0]
    assert row.timeout and not row.collision and 0.0 < row.min_clearance < 1.0


def test_perpendicular_passes_a_pillar_counter_clockwise():
    env = _single_obstacle(
        3, Cylinder((12.0, 0.0), 0.5, 0.0, 40.0), (0.0, 0.0, 10.0), (25.0, 0.0, 10.0), max_episode_steps=600
    )
    row, traj = _fly("perpendicular", env)
    assert row.success and not row.collision
    at = traj.positions[np.argmin(np.abs(traj.positions[:, 0] - 12.0))]
    assert at[1] > 0.5  # left of the +x heading
    assert np.ptp(traj.positions[:, 2]) < 0.5  # the augmentation is horizontal


@pytest.mark.parametrize("name", ["climb", "combined"])
def test_climb_laws_go_over_a_low_building(name):
    house = Box((12.0, 0.0, 4.0), (2.0, 30.0, 4.0))  # 8 m high, 60 m wide: no way round nearby
    env = _single_obstacle(3, house, (0.0, 0.0, 5.0), (25.0, 0.0, 5.0), max_episode_steps=1500)
    row, traj = _fly(name, env)
    assert row.success and not row.collision
    assert traj.positions[:, 2].max() > 8.0


def test_cone_turn_climbs_over_a_sphere():
    from radar_avoid_gym.geometry.primitives import Sphere

    env = _single_obstacle(
        3, Sphere((12.0, 0.0, 10.0), 1.0), (0.0, 0.0, 10.0), (25.0, 0.0, 10.0), max_episode_steps=600
    )
    row, traj = _fly("turn", env)
    assert row.success and not row.collision
    assert traj.positions[:, 2].max() > 10.5  # eq. 13 with gamma = 90 deg points up


def _obs2(lay, r0, vel, axis=(0.0, 1.0), goal=(0.0, 50.0)):
    return lay.build(np.array([[r0]]), np.array([axis]), np.array([vel]), np.zeros((1, 2)), np.array([goal]))[0]


def test_apply_modes_of_the_turn():
    env = _env(2)
    v_max = env_config(env).vehicle.v_max
    lay = make_policy("turn", env).layout
    basic = make_policy("basic", env)
    far = _obs2(lay, 4.0, (0.0, 2.0))  # in sight, beyond r_cr + r_avoid = 1.67 m
    near = _obs2(lay, 1.2, (0.0, 2.0))  # inside it
    slow = _obs2(lay, 1.2, (0.0, 0.05))

    def extra(mode, obs):
        law = make_policy("turn", env, apply=mode, v_mag=0.5)  # small: nothing saturates
        return (law.predict(obs)[0] - basic.predict(obs)[0]) * v_max

    k_far = basic.perceive(far[None]).k[0]
    assert 0.05 < k_far < 0.2
    np.testing.assert_allclose(extra("k_avoid", far), [0.5 * k_far, 0.0], atol=1e-5)
    np.testing.assert_allclose(extra("modification", far), [0.5, 0.0], atol=1e-5)
    np.testing.assert_allclose(extra("critical", far), [0.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(extra("critical", near), [0.5, 0.0], atol=1e-5)
    np.testing.assert_allclose(extra("slow", near), [0.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(extra("slow", slow), [0.5, 0.0], atol=1e-5)


def test_radar_direction_at_hover_is_the_reported_axis():
    env = _env(2)
    law = make_policy("turn", env)
    p = law.perceive(_obs2(law.layout, 2.0, (0.0, 0.0), axis=(0.6, 0.8))[None])
    np.testing.assert_allclose(p.e0[0], [0.6, 0.8], atol=1e-6)  # the frozen axis, not the (zero) velocity
    assert p.detected[0] and p.r0[0] == pytest.approx(2.0, rel=1e-6)
    clear = law.perceive(_obs2(law.layout, 15.0, (0.0, 2.0))[None])
    assert not clear.detected[0] and clear.k[0] == 0.0


def test_safe_law_phases():
    env = _env(2)
    law = make_policy("safe", env, evade_distance=1.0)
    lay = law.layout
    # cruising at 2 m/s, obstacle 1.2 m ahead (inside r_cr + r_avoid = 1.67 m): brake at a_max
    a, state = law.predict(_obs2(lay, 1.2, (0.0, 2.0)))
    assert state[0, 0] == 1.0
    cfg = env_config(env).vehicle
    v_cmd = a * cfg.v_max
    np.testing.assert_allclose((v_cmd - [0.0, 2.0]) / cfg.tau_v, [0.0, -cfg.a_max], atol=1e-4)
    # at rest: sidestep to the right (east when heading north) at full authority
    a, state = law.predict(_obs2(lay, 1.0, (0.0, 0.0)), state=state)
    assert state[0, 0] == 2.0
    np.testing.assert_allclose(a, [1.0, 0.0], atol=1e-5)
    # sidestep done after 1 m at 2 m/s (0.05 s steps: 10 steps), then cruise again
    for _ in range(10):
        a, state = law.predict(_obs2(lay, 15.0, (2.0, 0.0), axis=(1.0, 0.0)), state=state)
    assert state[0, 0] == 0.0
    # a new episode resets the phase
    _, state = law.predict(_obs2(lay, 1.2, (0.0, 2.0)), state=state)
    _, state = law.predict(_obs2(lay, 15.0, (0.0, 2.0)), state=state, episode_start=np.array([True]))
    assert state[0, 0] == 0.0


def test_climb_law_climbs_its_step_then_continues():
    env = _env(3)
    law = make_policy("climb", env, climb_step=2.0)
    lay = law.layout

    def obs(r0, vel, z, axis=(1.0, 0.0, 0.0)):
        return lay.build(
            np.array([[r0]]), np.array([axis]), np.array([vel]), np.array([[0.0, 0.0, z]]), np.array([[50.0, 0.0, z]])
        )[0]

    _, state = law.predict(obs(1.0, (0.05, 0.0, 0.0), 5.0))  # at hover in front of a wall: brake, then climb
    _, state = law.predict(obs(1.0, (0.0, 0.0, 0.0), 5.0), state=state)
    assert state[0, 0] == 2.0 and state[0, 1] == pytest.approx(5.0, abs=1e-4)
    a, state = law.predict(obs(15.0, (0.0, 0.0, 1.0), 6.0, axis=(0.0, 0.0, 1.0)), state=state)
    np.testing.assert_allclose(a * 3.0, [0.0, 0.0, law.v_climb], atol=1e-5)
    a, state = law.predict(obs(15.0, (0.0, 0.0, 1.5), 7.01, axis=(0.0, 0.0, 1.0)), state=state)
    assert state[0, 0] == 0.0 and a[0] > 0.9  # continues toward the goal


# ---------------------------------------------------------------------------- failure modes and variants
def test_variants_are_marked_not_the_papers_and_the_paper_laws_keep_their_names():
    from radar_avoid_gym.baselines import PAPER_LAWS, VARIANTS

    assert VARIANTS == ("turn_follow", "random_cycle", "wall_follow")
    assert {"random", "turn", "safe", "perpendicular", "climb", "combined"} <= set(PAPER_LAWS)
    for name in VARIANTS:
        assert not LAWS[name].paper and "NOT the paper's" in LAWS[name].summary
        for cls in LAWS[name].classes.values():
            assert "NOT one of the paper's laws" in inspect.getdoc(cls)
    assert set(laws_for(2, include_variants=True)) == set(laws_for(2)) | {"turn_follow", "random_cycle", "wall_follow"}
    # the paper's laws are unchanged under their names
    assert LAWS["turn"].classes[2].__name__ == "Turn2DLaw" and LAWS["random"].classes[2].__name__ == "RandomLaw"


def _head_on_wall_rest(law: str):
    """The turn law at the default head-on wall at dt = 0.05 s: where it ends after 100 s."""
    from radar_avoid_gym.evaluation import evaluate

    (row,), (traj,) = evaluate(law, "RadarAvoid2D-v0", {"field": "wall", "dt": 0.05}, seeds=[0], record=True)
    p, axis = traj.positions[-1], traj.radar_axis[-1]
    g = traj.goal - p
    phi = np.degrees(np.arccos(np.dot(g, axis) / np.linalg.norm(g) / np.linalg.norm(axis)))
    return row, traj, phi


def test_turn_law_rest_point_angle_is_asin_vmag_over_vmax():
    row, traj, phi = _head_on_wall_rest("turn")
    assert row.timeout and not row.collision
    assert np.linalg.norm(traj.velocities[-1]) < 0.01  # at rest
    assert abs(phi - np.degrees(np.arcsin(0.95))) < 1.0  # sin(phi*) = v_mag / v_max
    assert 0.3 < traj.clearance[-1] < 1.0  # about 0.6 m from the wall


def test_turn_follow_has_no_rest_point():
    """With the turn's magnitude raised by eq. 6's opposing leftover, ``v_cmd . d >= k v_mag`` wherever eq. 6 acts."""
    env = _env(2, field="wall", dt=0.05)
    follow, turn = make_policy("turn_follow", env), make_policy("turn", env)
    rng = np.random.default_rng(3)
    obs = _random_observations(follow, 400, rng)
    p = follow.perceive(obs)
    d = follow.direction(p)
    v_max = follow.config.vehicle.v_max
    a_f, _ = follow.predict(obs)
    a_t, _ = turn.predict(obs)
    along = np.einsum("ij,ij->i", a_f.astype(float) * v_max, d)
    act = p.active & (p.k > 0.5)
    assert act.sum() > 20
    assert np.all(along[act] > 0.0)
    # the paper's turn can cancel: some commands with the obstacle in sight have no component along d
    assert np.any(np.abs(np.einsum("ij,ij->i", a_t.astype(float) * v_max, d)[act]) < np.abs(along[act]))


def test_random_cycle_fires_in_the_sampled_cycle():
    from radar_avoid_gym.baselines.avoidance import cycle_speed

    env = _env(2, dt=0.05)
    law = make_policy("random_cycle", env)
    assert law.v_trigger == pytest.approx(1.25 * cycle_speed(0.05, 0.5, 3.0))
    assert make_policy("random_cycle", _env(2, dt=0.01)).v_trigger == pytest.approx(0.1)  # the paper's v_min
    with pytest.raises(ValueError, match="cycle_margin"):
        make_policy("random_cycle", env, cycle_margin=1.0)
