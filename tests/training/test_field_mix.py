"""Training on a distribution of fields: FieldMix (curriculum by success rate over field kinds), its
wrapper, and a tiny training run on the distribution with memory (frame stack)."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import radar_avoid_gym  # noqa: E402,F401
from radar_avoid_gym.training import train  # noqa: E402
from radar_avoid_gym.training.curriculum import FIELD_MIXES, FieldMix  # noqa: E402
from radar_avoid_gym.training.envs import FieldMixWrapper, make_vec  # noqa: E402


def test_field_mix_advances_on_success_only():
    mix = FieldMix([[{"field": "forest", "density": 0.01}], [{"field": "urban"}]], threshold=0.5, window=4)
    for ok in (True, False, False, False, True):
        assert not mix.record(ok)
    assert mix.stage == 0
    assert mix.record(True)  # last 4: F F T T -> 50%
    assert mix.stage == 1 and mix.history[-1]["stage"] == 1
    for _ in range(10):
        assert not mix.record(True)  # the last stage stays
    assert mix.sample(np.random.default_rng(0)) == {"field": "urban"}


@pytest.mark.parametrize("bad", [[], [[]], [[{"density": 0.1}]], [["forest"]]])
def test_field_mix_refuses_bad_stages(bad):
    with pytest.raises(ValueError, match="FieldMix"):
        FieldMix(bad)


def test_field_mix_bad_threshold_and_unknown_name():
    with pytest.raises(ValueError, match="threshold"):
        FieldMix([[{"field": "forest"}]], threshold=0.0)
    with pytest.raises(ValueError, match="window"):
        FieldMix([[{"field": "forest"}]], window=0)
    with pytest.raises(ValueError, match="unknown field mix"):
        FieldMix.named("nope")


def test_wrapper_draws_fields_of_the_stage_deterministically():
    hard = FIELD_MIXES["suite2d"][-1]
    names = []
    for _ in range(2):
        mix = FieldMix([hard])
        env = FieldMixWrapper(gym.make("RadarAvoid2D-v0"), mix)
        env.reset(seed=3)
        drawn = []
        for _ in range(12):
            src = env.unwrapped.field_source
            drawn.append((src.name, tuple(sorted(src.options.items()))))
            env.reset()
        names.append(drawn)
    assert names[0] == names[1]  # seeded
    kinds = {n for n, _ in names[0]}
    assert {"forest", "wall"} <= kinds and kinds <= {"forest", "urban", "wall"}
    # an episode's end is recorded in the mix
    env.reset(seed=0)
    n0 = mix.episodes
    done = False
    while not done:
        _, _, te, tr, _ = env.step(np.zeros(2, dtype=np.float32))
        done = te or tr
    assert mix.episodes == n0 + 1


@pytest.mark.slow
def test_tiny_training_on_the_field_distribution(tmp_path):
    kw = {"field_mix": "suite2d", "max_episode_steps": 40}
    venv, backend = make_vec("RadarAvoid2D-v0", 2, 0, kw, frame_stack=3)
    assert backend == "dummy" and venv.observation_space.shape == (24,)
    venv.close()
    meta = train.train(
        "ppo",
        "RadarAvoid2D-v0",
        out=str(tmp_path / "r"),
        timesteps=128,
        seed=0,
        env_kwargs=kw,
        n_envs=2,
        shield=True,
        frame_stack=3,
        curriculum=False,
        native=False,
        hyperparams={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
        progress_bar=False,
        tensorboard=False,
        eval_freq=64,
        eval_episodes=2,
        checkpoint_freq=64,
    )
    assert meta["env_kwargs"]["field_mix"] == "suite2d" and meta["frame_stack"] == 3
    saved = json.loads((tmp_path / "r" / "train_meta.json").read_text())
    assert saved["timesteps"] >= 128 and (tmp_path / "r" / "model.zip").exists()


@pytest.mark.slow
def test_a_retrain_from_the_same_settings_is_identical(tmp_path):
    """Same command, same code, same machine: the same evaluation history and the same weights."""
    import torch
    from stable_baselines3 import PPO

    kw = {"field_mix": "suite2d", "max_episode_steps": 40}
    common = dict(
        timesteps=128,
        seed=3,
        env_kwargs=kw,
        n_envs=2,
        shield=True,
        frame_stack=2,
        curriculum=False,
        native=False,
        hyperparams={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
        progress_bar=False,
        tensorboard=False,
        eval_freq=64,
        eval_episodes=2,
        checkpoint_freq=64,
    )
    metas = [train.train("ppo", "RadarAvoid2D-v0", out=str(tmp_path / f"r{i}"), **common) for i in (0, 1)]
    assert metas[0]["eval"] == metas[1]["eval"] and metas[0]["field_mix"] == metas[1]["field_mix"]
    p0, p1 = (PPO.load(str(tmp_path / f"r{i}" / "model.zip"), device="cpu").policy.state_dict() for i in (0, 1))
    assert all(torch.equal(p0[k], p1[k]) for k in p0)


def test_resume_continues_the_field_mix_stage(tmp_path):
    kw = {"field_mix": "suite2d", "max_episode_steps": 20}
    common = dict(
        seed=0,
        env_kwargs=kw,
        n_envs=2,
        frame_stack=0,
        curriculum=False,
        native=False,
        hyperparams={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
        progress_bar=False,
        tensorboard=False,
        eval_freq=64,
        eval_episodes=2,
        checkpoint_freq=64,
    )
    out = str(tmp_path / "r")
    first = train.train("ppo", "RadarAvoid2D-v0", out=out, timesteps=128, **common)
    assert first["field_mix"]["episodes"] > 0
    again = train.train("ppo", "RadarAvoid2D-v0", out=out, timesteps=192, resume=True, **common)
    assert again["field_mix"]["episodes"] > first["field_mix"]["episodes"]  # counted on, not from 0
    assert again["field_mix"]["stage"] >= first["field_mix"]["stage"]


def test_field_mix_restore_checks_the_stage():
    mix = FieldMix.named("suite2d")
    mix.restore({"stage": 2, "episodes": 7, "history": [{"episodes": 5, "success_rate": 0.7, "stage": 1}]})
    assert (mix.stage, mix.episodes, len(mix.history)) == (2, 7, 1)
    with pytest.raises(ValueError, match="stage 9"):
        mix.restore({"stage": 9})


@pytest.mark.parametrize("name", sorted(FIELD_MIXES))
def test_every_spec_of_every_named_mix_makes_a_field_that_flies(name):
    """A misspelt option in a mix would only fail when its stage is reached, deep in a training run."""
    env_id = "RadarAvoid3D-v0" if name.endswith("3d") else "RadarAvoid2D-v0"
    for stage in FIELD_MIXES[name]:
        for spec in stage:
            env = gym.make(env_id, **spec)
            obs, _ = env.reset(seed=7)
            obs, *_ = env.step(env.action_space.sample())
            assert env.observation_space.contains(obs), (name, spec)
            env.close()
