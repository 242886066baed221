"""The multi-vehicle training adapters: SB3 (every vehicle a VecEnv slot) and RLlib's multi-agent API."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")  # the SB3 adapter is an SB3 VecEnv (the train extra)

from radar_avoid_gym.multi.sb3 import MultiVehicleVecEnv  # noqa: E402


def _run(venv, steps, rng):
    out = []
    for _ in range(steps):
        acts = rng.uniform(-1, 1, (venv.num_envs, venv.action_space.shape[0])).astype(np.float32)
        venv.step_async(acts)
        out.append(venv.step_wait())
    return out


@pytest.mark.parametrize("dim", [2, 3])
def test_sb3_vec_env_slots_are_vehicles_and_fields_expire(dim):
    venv = MultiVehicleVecEnv(
        dim=dim,
        num_fields=2,
        num_vehicles=3,
        max_episode_steps=40,
        layout="swap",
        field="empty",
        start=(0.0, 0.0) + ((5.0,) if dim == 3 else ()),
        goal=(12.0, 0.0) + ((5.0,) if dim == 3 else ()),
    )
    assert venv.num_envs == 6 and venv.observation_space.shape == venv.batch.core.obs.shape[1:]
    venv.seed(0)
    obs = venv.reset()
    assert obs.shape == (6, venv.observation_space.shape[0])
    rng = np.random.default_rng(0)
    steps = _run(venv, 40, rng)
    # the 40th step ends every field: every slot done, truncated unless it terminated then
    o, r, dones, infos = steps[-1]
    assert dones.all()
    for d, info in zip(dones, infos):
        assert "terminal_observation" in info
    # a slot done earlier (a terminal episode) respawned at its start
    early = [(k, i) for k, (_, _, d, _) in enumerate(steps[:-1]) for i in np.flatnonzero(d)]
    for k, i in early:
        info = steps[k][3][i]
        assert info["TimeLimit.truncated"] is False and (info["is_success"] or info["collision"])
    # the same seed gives the same run
    venv.seed(0)
    venv.reset()
    again = _run(venv, 40, np.random.default_rng(0))
    for (o1, r1, d1, _), (o2, r2, d2, _) in zip(steps, again):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)


def test_sb3_vec_env_waits_while_the_start_is_taken():
    venv = MultiVehicleVecEnv(
        dim=2,
        num_fields=1,
        num_vehicles=2,
        max_episode_steps=500,
        field="empty",
        layout="swap",
        start=(0.0, 0.0),
        goal=(6.0, 0.0),
    )
    venv.seed(1)
    venv.reset()
    core = venv.batch.core
    # park uav_1 on uav_0's start, then end uav_0's episode: it must wait until the start is clear
    core.live[0] = False
    core.position[1] = core.start[0]
    venv._join(np.array([0]))
    assert not core.live[0]
    core.position[1] = core.start[0] + np.array([3.0, 0.0])
    venv._join(np.array([0]))
    assert core.live[0]


@pytest.mark.slow
def test_ppo_smoke_run_on_the_sb3_adapter():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    venv = VecMonitor(MultiVehicleVecEnv(dim=2, num_fields=2, num_vehicles=4, max_episode_steps=200))
    venv.seed(0)
    model = PPO("MlpPolicy", venv, n_steps=128, batch_size=256, n_epochs=1, seed=0)
    model.learn(2048)
    assert model.num_timesteps >= 2048
    assert len(model.ep_info_buffer) > 0  # vehicles finished episodes (respawned or the field expired)


@pytest.mark.parametrize(
    "kwargs,needle",
    [
        ({"num_fields": 0}, "num_fields"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
        ({"info_keys": ("bogus",)}, "info_keys"),
        ({"num_fields": 100, "num_vehicles": 100}, "num_fields"),
    ],
)
def test_sb3_adapter_bad_arguments(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        MultiVehicleVecEnv(**kwargs)


@pytest.mark.ray
@pytest.mark.slow
def test_rllib_multi_agent_env_ends_episodes_and_trains():
    ray = pytest.importorskip("ray")
    from radar_avoid_gym.multi.rllib import RadarAvoidMultiAgentEnv, ppo_config

    env = RadarAvoidMultiAgentEnv({"dim": 2, "num_vehicles": 2, "max_episode_steps": 30})
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"uav_0", "uav_1"}
    for _ in range(30):
        obs, rew, terms, truncs, _ = env.step({a: np.zeros(2, np.float32) for a in env.agents})
        if terms["__all__"] or truncs["__all__"]:
            break
    assert truncs["__all__"] and not terms["__all__"]  # hovering until the time limit
    if ray.is_initialized():  # pragma: no cover
        ray.shutdown()
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        algo = ppo_config(
            {"dim": 2, "num_vehicles": 3, "max_episode_steps": 100},
            train_batch_size=600,
            minibatch_size=200,
            num_epochs=1,
        ).build_algo()
        res = algo.train()
        algo.stop()
    finally:
        ray.shutdown()
    steps = res["env_runners"]["num_agent_steps_sampled_lifetime"]
    assert set(steps) == {"uav_0", "uav_1", "uav_2"} and sum(steps.values()) >= 600
