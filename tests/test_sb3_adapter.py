"""The SB3 adapter over the native vector env: SB3 semantics, wrappers, PPO and evaluate_policy."""

from __future__ import annotations

import multiprocessing

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize  # noqa: E402

import radar_avoid_gym  # noqa: E402,F401
from radar_avoid_gym.envs.vector import RadarAvoid2DVectorEnv  # noqa: E402
from radar_avoid_gym.sb3 import RadarAvoidSB3VecEnv, make_sb3_vec_env  # noqa: E402

# a small dense forest with short episodes: collisions, successes and time-outs within a few dozen steps
KW = dict(density=0.2, tree_radius=0.6, start=(0.0, 0.0), goal=(3.5, 0.0), padding=6.0, max_episode_steps=40)


def actions(n: int, steps: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    angle = rng.uniform(np.pi / 3, 5 * np.pi / 3, n)
    heading = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    heading[::2] = (1.0, 0.0)
    return (heading[None] + rng.uniform(-0.3, 0.3, (steps, n, 2))).astype(np.float32)


def test_same_data_as_dummy_vec_env_of_single_envs():
    n, seed = 3, 4
    ours = RadarAvoidSB3VecEnv("RadarAvoid2D-v0", num_envs=n, **KW)
    ref = DummyVecEnv([lambda: gym.make("RadarAvoid2D-v0", **KW) for _ in range(n)])
    ours.seed(seed)
    ref.seed(seed)
    np.testing.assert_array_equal(ours.reset(), ref.reset())
    assert ours.reset_infos[0]["clearance"] == ref.reset_infos[0]["clearance"]
    ends = 0
    for a in actions(n, 100):
        o1, r1, d1, i1 = ours.step(a)
        o2, r2, d2, i2 = ref.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1.dtype == r2.dtype == np.float32
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for a_info, b_info in zip(i1, i2):
            for k in ("is_success", "collision", "cost", "clearance", "TimeLimit.truncated"):
                assert a_info.get(k) == b_info.get(k), k
            assert ("terminal_observation" in a_info) == ("terminal_observation" in b_info)
            if "terminal_observation" in a_info:
                np.testing.assert_array_equal(a_info["terminal_observation"], b_info["terminal_observation"])
                assert set(a_info["episode"]) >= {"r", "l", "success"}
                ends += 1
        for k in range(n):
            assert ours.reset_infos[k]["goal_distance"] == ref.reset_infos[k]["goal_distance"]
    assert ends >= 6
    truncs = [info["TimeLimit.truncated"] for info in i1 if "TimeLimit.truncated" in info]
    assert all(isinstance(t, bool) for t in truncs)


def test_vec_monitor_vec_normalize_ppo_and_evaluate_policy():
    venv = make_sb3_vec_env("RadarAvoid2D-v0", n_envs=4, seed=0, **KW)
    assert isinstance(venv, VecMonitor)
    norm = VecNormalize(venv, norm_reward=True)
    model = PPO(
        "MlpPolicy",
        norm,
        n_steps=32,
        batch_size=64,
        n_epochs=1,
        seed=0,
        device="cpu",
        policy_kwargs=dict(net_arch=[16]),
    )
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    assert len(model.ep_info_buffer) > 0  # VecMonitor's episode statistics reached the logger
    assert multiprocessing.active_children() == []  # no subprocesses
    norm.training = False
    norm.norm_reward = False
    mean, std = evaluate_policy(model, norm, n_eval_episodes=6, deterministic=True, warn=True)
    assert np.isfinite(mean) and np.isfinite(std)
    rewards, lengths = evaluate_policy(model, venv, n_eval_episodes=4, return_episode_rewards=True)
    assert len(rewards) == 4 and all(0 < n <= KW["max_episode_steps"] for n in lengths)


def test_attributes_methods_and_wrappers():
    venv = RadarAvoidSB3VecEnv("RadarAvoid2D-v0", num_envs=3, info_keys="all", **KW)
    venv.seed(0)
    obs = venv.reset()
    assert obs.shape == (3, 8)
    assert venv.get_attr("render_mode") == [None] * 3
    worlds = venv.get_attr("world")
    assert len({id(w) for w in worlds}) == 3
    assert venv.get_attr("start", indices=[1])[0].shape == (2,)
    assert venv.get_attr("config")[0] is venv.vector_env.config
    assert venv.has_attr("np_random") and not venv.has_attr("no_such_thing")
    frames = venv.env_method("render_frame", indices=[0, 2])
    assert len(frames) == 2 and frames[0].dim == 2
    assert venv.env_method("get_wrapper_attr", "goal", indices=0)[0].shape == (2,)
    with pytest.raises(AttributeError, match="no method"):
        venv.env_method("reset")
    assert venv.env_is_wrapped(Monitor) == [False, False, False]
    with pytest.raises(AttributeError, match="read-only"):
        venv.set_attr("world", None)
    venv.set_attr("tag", "x", indices=[1])
    assert venv.get_attr("tag", indices=1) == ["x"]
    venv.set_attr("episode_statistics", False)
    assert venv.vector_env.episode_statistics is False
    with pytest.raises(ValueError, match="shared"):
        venv.set_attr("episode_statistics", True, indices=[0])
    _, _, _, infos = venv.step(np.zeros((3, 2), dtype=np.float32))
    assert set(infos[0]) >= {"position", "radar", "reward_terms", "is_success"}
    assert set(infos[0]["reward_terms"]) == {"progress", "time", "proximity", "goal", "collision"}
    venv.close()


def test_seeding_and_bad_arguments():
    def first_obs(seed):
        venv = RadarAvoidSB3VecEnv("RadarAvoid2D-v0", num_envs=2, **KW)
        venv.seed(seed)
        return venv.reset()

    np.testing.assert_array_equal(first_obs(1), first_obs(1))
    assert not np.array_equal(first_obs(1), first_obs(2))
    np.testing.assert_array_equal(first_obs(1)[1], first_obs(2)[0])  # seed + i
    with pytest.raises(ValueError, match="SAME_STEP"):
        RadarAvoidSB3VecEnv(RadarAvoid2DVectorEnv(num_envs=2))
    with pytest.raises(ValueError, match="info_keys"):
        RadarAvoidSB3VecEnv("RadarAvoid2D-v0", info_keys="some")


@pytest.mark.parametrize("seed", [True, np.True_, -1, 1.5, "1"])
def test_bad_seeds_and_n_envs_are_refused_before_anything_is_built(seed):
    with pytest.raises(ValueError, match="seed must be None or an integer >= 0"):
        make_sb3_vec_env("RadarAvoid2D-v0", n_envs=2, seed=seed)
    venv = RadarAvoidSB3VecEnv("RadarAvoid2D-v0", num_envs=2, **KW)
    with pytest.raises(ValueError, match="seed must be None or an integer >= 0"):
        venv.seed(seed)
    for n in (0, 4097, True, 2.0):
        with pytest.raises(ValueError, match=r"n_envs must be an integer in \[1, 4096\]"):
            make_sb3_vec_env("RadarAvoid2D-v0", n_envs=n)
    # a NumPy integer seed is the Python one
    a = make_sb3_vec_env("RadarAvoid2D-v0", n_envs=2, seed=np.int64(5), monitor=False, **KW).reset()
    b = make_sb3_vec_env("RadarAvoid2D-v0", n_envs=2, seed=5, monitor=False, **KW).reset()
    np.testing.assert_array_equal(a, b)
