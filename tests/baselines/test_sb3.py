"""Every law runs unchanged under Stable-Baselines3's evaluate_policy (single env and a VecEnv of 2)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402

import radar_avoid_gym  # noqa: E402,F401
from radar_avoid_gym.baselines import LAWS, make_policy  # noqa: E402

SHORT = {
    2: ("RadarAvoid2D-v0", {"field": "forest", "density": 0.03, "start": (0.0, 0.0), "goal": (15.0, 0.0)}),
    3: ("RadarAvoid3D-v0", {"field": "mixed", "density": 3.0, "start": (0.0, 0.0, 10.0), "goal": (15.0, 0.0, 10.0)}),
}
CASES = [(name, dim) for name, info in LAWS.items() for dim in info.dims]


@pytest.mark.filterwarnings("ignore")
@pytest.mark.parametrize("name,dim", CASES)
def test_evaluate_policy_runs_every_law(name, dim):
    env_id, kw = SHORT[dim]
    env = Monitor(gym.make(env_id, max_episode_steps=200, **kw))
    env.reset(seed=0)
    policy = make_policy(name, env, seed=0)
    rewards, lengths = evaluate_policy(policy, env, n_eval_episodes=2, return_episode_rewards=True)
    assert len(rewards) == 2 and all(np.isfinite(rewards)) and all(1 <= n <= 200 for n in lengths)
    venv = make_vec_env(env_id, n_envs=2, seed=1, env_kwargs={"max_episode_steps": 200, **kw})
    mean, std = evaluate_policy(policy, venv, n_eval_episodes=4)
    assert np.isfinite(mean) and np.isfinite(std)
    venv.close()
