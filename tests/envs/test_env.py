"""The single environments: API checks, determinism, argument validation, actions, info."""

from __future__ import annotations

import warnings

import gymnasium as gym
import math

import numpy as np
import pymunk
import pytest
from gymnasium.utils.env_checker import check_env

import radar_avoid_gym
from radar_avoid_gym.geometry import Circle, Segment, World

IDS = radar_avoid_gym.ENV_IDS


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_check_env(env_id):
    pytest.importorskip("matplotlib")  # the rgb_array mode draws with it (the render extra)
    for mode in (None, "rgb_array"):
        env = gym.make(env_id, render_mode=mode)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env.unwrapped)
        env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_check_env_without_warnings(env_id):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(env, warn=True)


def _rollout(env, seed, n=60, action_seed=0):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    frames = [obs]
    rewards = []
    for _ in range(n):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        frames.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(frames), np.array(rewards), env.unwrapped.world.shapes


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_episode_other_seed_other_field(env_id):
    env = gym.make(env_id)
    a = _rollout(env, 3)
    b = _rollout(env, 3)
    c = _rollout(env, 4)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert a[2] == b[2]
    assert a[2] != c[2]


@pytest.mark.parametrize("env_id", IDS)
def test_time_limit_follows_dt(env_id):
    env = gym.make(env_id)
    assert env.spec.max_episode_steps is None  # the env truncates itself, in seconds of flight
    assert env.unwrapped.max_episode_steps == radar_avoid_gym.MAX_EPISODE_STEPS
    for dt, flight, steps in ((0.01, 100.0, 10000), (0.05, 1.0, 20), (0.1, 0.53, 5)):
        e = gym.make(env_id, field="empty", dt=dt, max_flight_time=flight)
        assert e.unwrapped.max_episode_steps == steps
    e = gym.make(env_id, field="empty", dt=0.1, max_flight_time=0.5)
    e.reset(seed=0)
    zero = np.zeros(e.action_space.shape, np.float32)
    for i in range(5):
        _, _, term, trunc, _ = e.step(zero)
        assert trunc == (i == 4) and not term
    with pytest.raises(RuntimeError, match="reset"):
        e.step(zero)
    assert gym.make(env_id, max_flight_time=math.inf).unwrapped.max_episode_steps is None
    short = gym.make(env_id, field="empty", max_episode_steps=5)
    short.reset(seed=0)
    for i in range(5):
        _, _, term, trunc, _ = short.step(np.zeros(short.action_space.shape, np.float32))
    assert trunc and not term


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": 0.5}, "dt"),
        ({"radar_range": -1.0}, "radar_range"),
        ({"radar_fov_deg": 180.0}, "radar_fov_deg"),
        ({"radar_bins": 0}, "radar_bins"),
        ({"radar_bins": 2.5}, "radar_bins"),
        ({"radar_range_noise": -0.1}, "radar_range_noise"),
        ({"radar_miss_prob": 1.5}, "radar_miss_prob"),
        ({"radar_false_alarm_prob": float("nan")}, "radar_false_alarm_prob"),
        ({"vehicle_radius": -0.1}, "vehicle_radius"),
        ({"v_max": 0.0}, "v_max"),
        ({"a_max": float("inf")}, "a_max"),
        ({"tau_v": -1.0}, "tau_v"),
        ({"tau_x": 0.0}, "tau_x"),
        ({"r_avoid": -1.0}, "r_avoid"),
        ({"goal_radius": 0.0}, "goal_radius"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"desnity": 0.01}, "desnity"),
        ({"density": 50.0}, "density"),
        ({"field": "nowhere"}, "nowhere"),
        ({"start": [0.0]}, "start"),
        ({"goal": [np.nan, 0.0, 0.0]}, "goal"),
    ],
)
@pytest.mark.parametrize("env_id", IDS)
def test_bad_arguments_raise_value_error_naming_them(env_id, kwargs, name):
    with pytest.raises(ValueError, match=name):
        gym.make(env_id, **kwargs)


def test_dimension_specific_fields_are_rejected():
    with pytest.raises(ValueError, match="village"):
        gym.make("RadarAvoid2D-v0", field="village")


@pytest.mark.parametrize("env_id", IDS)
def test_nan_and_out_of_range_actions(env_id):
    env = gym.make(env_id, field="empty")
    env.reset(seed=0)
    d = env.action_space.shape[0]
    _, _, _, _, info = env.step(np.full(d, np.nan, np.float32))
    assert info["action_invalid"]
    # a NaN command is the zero command: from rest the vehicle stays put
    assert np.allclose(info["velocity"], 0.0)
    env.reset(seed=0)
    _, _, _, _, info_big = env.step(np.full(d, 100.0, np.float32))
    env.reset(seed=0)
    _, _, _, _, info_unit = env.step(np.full(d, 1.0, np.float32) / np.sqrt(d))
    assert not info_big["action_invalid"]
    # out of range actions are norm-saturated: same as the unit vector in that direction
    np.testing.assert_allclose(info_big["velocity"], info_unit["velocity"])


@pytest.mark.parametrize("env_id", IDS)
def test_info_contents(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=1)
    cfg = env.unwrapped.config
    for key in (
        "position",
        "velocity",
        "radar",
        "radar_axis",
        "clearance",
        "collision",
        "cost",
        "is_success",
        "reward_terms",
    ):
        assert key in info
    _, reward, _, _, info = env.step(env.action_space.sample())
    assert info["radar"].shape == (cfg.radar.bins,)
    assert np.all((info["radar"] >= 0) & (info["radar"] <= cfg.radar.range))
    assert reward == pytest.approx(sum(info["reward_terms"].values()))
    assert info["cost"] == float(info["clearance"] < cfg.task.r_avoid)
    exact = env.unwrapped.world.clearance(info["position"][None, :])[0]
    assert info["clearance"] == pytest.approx(min(exact, cfg.radar.range) - cfg.vehicle.radius, abs=1e-9)


@pytest.mark.parametrize("env_id", IDS)
def test_observation_layout_round_trip(env_id):
    env = gym.make(env_id)
    env.reset(seed=2)
    for _ in range(10):
        obs, _, _, _, info = env.step(env.action_space.sample())
    d = env.unwrapped.layout.decode(obs)
    np.testing.assert_allclose(d["ranges"], info["radar"], rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(d["velocity"], info["velocity"], atol=1e-5)
    np.testing.assert_allclose(d["radar_axis"], info["radar_axis"], atol=1e-6)
    to_goal = env.unwrapped.goal - info["position"]
    np.testing.assert_allclose(d["goal_vector"], to_goal * min(1.0, 100.0 / np.linalg.norm(to_goal)), atol=1e-3)
    assert env.observation_space.contains(obs)


def test_collision_terminates_and_stops_at_contact():
    wall = World(2, [Segment((5.0, -50.0), (5.0, 50.0), 0.0)])
    env = gym.make("RadarAvoid2D-v0", field=wall, start=[0.0, 0.0], goal=[10.0, 0.0], r_avoid=0.5)
    env.reset(seed=0)
    for _ in range(400):
        _, r, term, trunc, info = env.step(np.array([1.0, 0.0], np.float32))
        if term:
            break
    assert term and info["collision"] and not info["is_success"]
    assert info["position"][0] == pytest.approx(5.0, abs=1e-6)
    assert info["reward_terms"]["collision"] < 0


def test_goal_reached_is_success():
    env = gym.make("RadarAvoid3D-v0", field="empty", start=[0.0, 0.0, 10.0], goal=[8.0, 0.0, 10.0])
    env.reset(seed=0)
    for _ in range(400):
        _, _, term, _, info = env.step(np.array([1.0, 0.0, 0.0], np.float32))
        if term:
            break
    assert term and info["is_success"] and not info["collision"]


def test_pymunk_space_as_world():
    space = pymunk.Space()
    space.add(pymunk.Circle(space.static_body, 1.0, (10.0, 0.0)))
    space.add(pymunk.Segment(space.static_body, (20.0, -5.0), (20.0, 5.0), 0.2))
    env = gym.make("RadarAvoid2D-v0", field=space, start=[0.0, 0.0], goal=[30.0, 0.0])
    _, info = env.reset(seed=0)
    assert info["radar"][0] == pytest.approx(9.0)
    with pytest.raises(ValueError, match="start and goal"):
        gym.make("RadarAvoid2D-v0", field=space)
    with pytest.raises(ValueError, match="2D world"):
        gym.make("RadarAvoid3D-v0", field=space, start=[0, 0, 1], goal=[1, 1, 1])


def test_world_and_options_conflict():
    w = World(2, [Circle((10.0, 0.0), 1.0)])
    with pytest.raises(ValueError, match="density"):
        gym.make("RadarAvoid2D-v0", field=w, start=[0, 0], goal=[20, 0], density=0.1)
    with pytest.raises(ValueError, match="inside or touching an obstacle"):
        gym.make("RadarAvoid2D-v0", field=w, start=[10, 0], goal=[20, 0])


@pytest.mark.slow
@pytest.mark.parametrize("env_id", IDS)
def test_rgb_render_and_record_video(env_id, tmp_path):
    from gymnasium.wrappers import RecordVideo

    env = gym.make(env_id, render_mode="rgb_array", max_episode_steps=8)
    env = RecordVideo(env, str(tmp_path), episode_trigger=lambda e: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        done = term or trunc
    env.close()
    assert list(tmp_path.glob("*.mp4"))


def test_radar_noise_is_seeded_and_changes_ranges():
    kw = dict(field="wall", radar_range_noise=0.5, start=[10.0, 0.0], goal=[10.0, 60.0])
    env = gym.make("RadarAvoid2D-v0", **kw)
    env_clean = gym.make("RadarAvoid2D-v0", field="wall", start=[10.0, 0.0], goal=[10.0, 60.0])
    a, b, c = [], [], []
    for e, store, seed in ((env, a, 0), (env, b, 0), (env_clean, c, 0)):
        e.reset(seed=seed)
        for _ in range(150):
            _, _, term, _, info = e.step(np.array([0.0, 1.0], np.float32))
            store.append(info["radar"][0])
            if term:
                break
    np.testing.assert_array_equal(a, b)
    seen = np.array(c) < 15.0
    assert seen.any() and not np.allclose(np.array(a)[seen[: len(a)]], np.array(c)[seen])


# ------------------------------------------------------------------ bad input (issue 10)
def _wall_world(dim):
    from radar_avoid_gym.geometry import Circle, Sphere, World

    return World(dim, [Circle((5.0, 0.0), 1.0)] if dim == 2 else [Sphere((5.0, 0.0, 5.0), 1.0)])


@pytest.mark.parametrize("env_id", IDS)
def test_start_touching_the_hull_or_within_goal_radius_is_refused(env_id):
    dim = 3 if "3D" in env_id else 2
    z = (5.0,) if dim == 3 else ()
    world = _wall_world(dim)
    # 0.4 m from the obstacle surface with a 0.5 m vehicle: touching
    with pytest.raises(ValueError, match="start lies inside or touching"):
        gym.make(env_id, field=world, start=(3.6,) + (0.0,) + z, goal=(20.0, 0.0) + z, vehicle_radius=0.5)
    gym.make(env_id, field=world, start=(3.4, 0.0) + z, goal=(20.0, 0.0) + z, vehicle_radius=0.5)
    with pytest.raises(ValueError, match="within goal_radius"):
        gym.make(env_id, field="empty", start=(0.0, 0.0) + z, goal=(0.5, 0.0) + z)
    with pytest.raises(ValueError, match="within goal_radius"):
        gym.make(env_id, field="empty", start=(0.0, 0.0) + z, goal=(0.0, 0.0) + z)


@pytest.mark.parametrize("env_id", IDS)
def test_bad_endpoint_types_are_refused(env_id):
    dim = 3 if "3D" in env_id else 2
    for bad in (["1"] * dim, [True] * dim, [1 + 1j] * dim, "ab", [[0.0] * dim]):
        with pytest.raises(ValueError, match="start"):
            gym.make(env_id, field="empty", start=bad, goal=[50.0] * dim)


@pytest.mark.parametrize("env_id", IDS)
def test_step_action_validation(env_id):
    dim = 3 if "3D" in env_id else 2
    env = gym.make(env_id, field="empty", disable_env_checker=True).unwrapped
    env.reset(seed=0)
    for bad, err in (
        (np.zeros((1, dim)), ValueError),
        (np.zeros((dim, 1)), ValueError),
        (np.zeros(dim + 1), ValueError),
        (np.zeros(dim, dtype=bool), TypeError),
        (np.zeros(dim, dtype=complex), TypeError),
        (["a"] * dim, TypeError),
        ("up", TypeError),
    ):
        with pytest.raises(err, match="action"):
            env.step(bad)
    # NaN / inf: documented, the zero command and action_invalid
    v0 = env.core.velocity[0].copy()
    _, _, _, _, info = env.step(np.full(dim, np.nan))
    assert info["action_invalid"]
    _, _, _, _, info = env.step(np.array([np.inf] + [0.0] * (dim - 1)))
    assert info["action_invalid"]
    np.testing.assert_allclose(env.core.velocity[0], v0, atol=1e-12)  # at rest, the zero command keeps it


@pytest.mark.parametrize("env_id", IDS)
def test_huge_action_commands_v_max_along_its_direction(env_id):
    dim = 3 if "3D" in env_id else 2
    env = gym.make(env_id, field="empty", disable_env_checker=True).unwrapped
    env.reset(seed=0)
    a = np.zeros(dim)
    a[1] = 1e200
    for _ in range(300):
        _, _, _, _, info = env.step(a)
    assert not info["action_invalid"]
    v = env.core.velocity[0]
    assert v[1] == pytest.approx(env.config.vehicle.v_max, rel=1e-6) and abs(v[0]) < 1e-9


@pytest.mark.parametrize("env_id", IDS)
def test_step_after_termination_and_bad_reset_options(env_id):
    dim = 3 if "3D" in env_id else 2
    z = (5.0,) if dim == 3 else ()
    env = gym.make(env_id, field="empty", start=(0.0, 0.0) + z, goal=(1.5, 0.0) + z, disable_env_checker=True).unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(dim))
    env.reset(seed=0)
    a = np.zeros(dim)
    a[0] = 1.0
    for _ in range(100):
        _, _, term, trunc, _ = env.step(a)
        if term:
            break
    assert term
    with pytest.raises(RuntimeError, match="reset"):
        env.step(a)
    for bad in (5, "x", [1]):
        with pytest.raises(ValueError, match="options"):
            env.reset(options=bad)


def test_scenario_hook(monkeypatch):
    import sys
    import types

    calls = []

    def scenario_kwargs(name, dim):
        calls.append((name, dim))
        if name != "demo":
            raise ValueError(f"unknown scenario {name!r}; known: demo")
        return {"field": "forest", "tree_radius": 0.0, "dt": 0.01, "start": [0.0, 35.0], "goal": [100.0, 100.0]}

    mod = types.ModuleType("radar_avoid_gym.scenarios")
    mod.scenario_kwargs = scenario_kwargs
    monkeypatch.setitem(sys.modules, "radar_avoid_gym.scenarios", mod)
    env = gym.make("RadarAvoid2D-v0", scenario="demo", dt=0.02)
    u = env.unwrapped
    assert calls == [("demo", 2)]
    assert u.config.vehicle.dt == 0.02  # the explicit argument wins
    assert u.field_source.options["tree_radius"] == 0.0 and u.max_episode_steps == 5000
    env.reset(seed=0)
    assert all(s.radius == 0.0 for s in u.field.shapes)
    with pytest.raises(ValueError, match="known: demo"):
        gym.make("RadarAvoid2D-v0", scenario="nope")
    with pytest.raises(ValueError, match="scenario"):
        gym.make("RadarAvoid2D-v0", scenario=3)
    from radar_avoid_gym.envs.vector import RadarAvoid2DVectorEnv

    vec = RadarAvoid2DVectorEnv(num_envs=2, scenario="demo")
    assert vec.max_episode_steps == 10000 and vec.config.vehicle.dt == 0.01
