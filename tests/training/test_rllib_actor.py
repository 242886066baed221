"""The plain-torch actor of a saved RLlib module (training/rllib_actor.py) acts as RLlib's module does, refuses
state dicts of another shape, and lets an RLlib agent ship to a store and load there without Ray."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import zipfile

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from radar_avoid_gym.jsonio import RecordError  # noqa: E402
from radar_avoid_gym.training import agents, train  # noqa: E402
from radar_avoid_gym.training import rllib_backend as rb  # noqa: E402
from radar_avoid_gym.training.spec import RunSpec  # noqa: E402

CONFIGS = [
    {"fcnet_hiddens": [16, 16], "fcnet_activation": "tanh", "vf_share_layers": False},
    {"fcnet_hiddens": [8], "fcnet_activation": "relu", "vf_share_layers": True},
    {"fcnet_hiddens": [8, 8], "head_fcnet_hiddens": [6], "head_fcnet_activation": "elu", "vf_share_layers": False},
    {"fcnet_hiddens": [8], "fcnet_activation": "swish", "free_log_std": True, "vf_share_layers": False},
]


def _rllib_module(model_config: dict, inference_only: bool, dim: int = 2):
    pytest.importorskip("ray")
    pytest.importorskip("tree")
    import torch
    from ray.rllib.algorithms.ppo.ppo_catalog import PPOCatalog
    from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule

    torch.manual_seed(0)
    return DefaultPPOTorchRLModule(
        catalog_class=PPOCatalog,
        observation_space=gym.spaces.Box(-1.0, 1.0, (4 + 2 * dim,), np.float32),
        action_space=gym.spaces.Box(-1.0, 1.0, (dim,), np.float32),
        inference_only=inference_only,
        model_config=model_config,
    )


@pytest.mark.ray
@pytest.mark.parametrize("inference_only", [True, False])
@pytest.mark.parametrize("model_config", CONFIGS, ids=lambda c: "-".join(f"{k}={v}" for k, v in c.items()))
def test_the_actor_acts_as_rllibs_module(tmp_path, model_config, inference_only):
    module = _rllib_module(model_config, inference_only)
    rb.save_module_safely(module, tmp_path)
    actor = rb.load_actor_safely(tmp_path)
    assert isinstance(actor, rb.ActorNet)
    x = np.random.default_rng(0).uniform(-3.0, 3.0, (256, 8)).astype(np.float32)
    ours, theirs = rb.RLlibPolicy(actor).predict(x)[0], rb.RLlibPolicy(module).predict(x)[0]
    np.testing.assert_allclose(ours, theirs, atol=1e-6)
    assert np.ptp(ours) > 0  # (not a constant: the comparison means something)
    # sampled actions: the same Gaussian (mean and spread over many draws of one observation)
    many = np.repeat(x[:1], 4000, axis=0)
    s = rb.RLlibPolicy(actor).predict(many, deterministic=False)[0]
    r = rb.RLlibPolicy(module).predict(many, deterministic=False)[0]
    np.testing.assert_allclose(s.mean(0), r.mean(0), atol=0.08)
    np.testing.assert_allclose(s.std(0), r.std(0), atol=0.08)


@pytest.mark.ray
def test_the_actor_refuses_another_architecture(tmp_path):
    import torch

    module = _rllib_module(CONFIGS[0], True)
    rb.save_module_safely(module, tmp_path)
    rec = json.loads((tmp_path / rb.MODULE_RECORD).read_text())
    sd = torch.load(tmp_path / rb.MODULE_STATE, weights_only=True)
    checked = rb.validate_module_record(rec, "rec")
    for change, match in (
        (lambda d: d.__setitem__("encoder.actor_encoder.net.mlp.2.weight", torch.zeros(16, 5)), "shape"),
        (lambda d: d.pop("pi.net.mlp.0.bias"), "not a Linear layer"),
        (lambda d: d.__setitem__("evil.weight", torch.zeros(1)), "does not use"),
        (lambda d: d.__setitem__("pi.net.mlp.0.weight", torch.full((4, 16), float("nan"))), "non-finite"),
    ):
        bad = dict(sd)
        change(bad)
        with pytest.raises(RecordError, match=match):
            rb.ActorNet(checked, bad, "rec")
    wide = dict(checked, model_config=dict(checked["model_config"], fcnet_hiddens=[16, 16, 16]))
    with pytest.raises(RecordError, match="the encoder has layers"):
        rb.ActorNet(wide, sd, "rec")
    norm = dict(checked, model_config=dict(checked["model_config"], fcnet_use_layernorm=True))
    with pytest.raises(RecordError, match="layer normalisation"):
        rb.ActorNet(norm, sd, "rec")


@pytest.fixture(scope="module")
def rllib_run(tmp_path_factory):
    ray = pytest.importorskip("ray")
    pytest.importorskip("tree")
    if ray.is_initialized():  # pragma: no cover - another module left it running
        ray.shutdown()
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    out = tmp_path_factory.mktemp("rllib") / "run"
    spec = RunSpec(
        algo="ppo",
        env_id="RadarAvoid2D-v0",
        backend="rllib",
        env_kwargs={"field": "empty", "start": [0.0, 0.0], "goal": [6.0, 0.0], "max_episode_steps": 60},
        shield=True,
        frame_stack=2,
        timesteps=256,
        seed=3,
        n_envs=2,
        eval_freq=256,
        eval_episodes=1,
        curriculum=False,
        hyperparams={"train_batch_size_per_learner": 128, "minibatch_size": 64, "num_epochs": 1, "fcnet_hiddens": [8]},
    )
    train.run(spec, out=str(out), verbose=0, log=lambda *a, **k: None)
    yield out
    ray.shutdown()


@pytest.mark.ray
@pytest.mark.slow
def test_an_rllib_run_ships_to_a_store_and_loads_there_without_ray(rllib_run, tmp_path):
    store = tmp_path / "store"
    store.mkdir()
    agents.ship(str(rllib_run), "rl-tiny", dest=str(store))
    meta = json.loads((store / "rl-tiny.json").read_text())
    assert meta["backend"] == "rllib" and meta["from_checkpoint"] == rb.FINAL_CHECKPOINT and meta["shield"] is True
    with zipfile.ZipFile(store / "rl-tiny.zip") as z:
        assert sorted(z.namelist()) == sorted([rb.MODULE_RECORD, rb.MODULE_STATE])
    stored, run = agents.load_agent_from(store, "rl-tiny"), agents.load_run(str(rllib_run))
    assert stored.frame_stack == run.frame_stack == 2 and stored.shield
    x = np.random.default_rng(1).uniform(-1.0, 1.0, (32, 8)).astype(np.float32)
    starts = np.ones(32, bool)
    np.testing.assert_array_equal(stored.predict(x, episode_start=starts)[0], run.predict(x, episode_start=starts)[0])
    # a fresh interpreter where `import ray` fails loads and flies it (the actor is plain torch)
    code = f"""
        import sys; sys.modules['ray'] = None
        import numpy as np
        from radar_avoid_gym.training import agents
        p = agents.load_agent_from({str(store)!r}, "rl-tiny")
        x = np.array({x[:4].tolist()!r}, np.float32)
        print(p.predict(x, episode_start=np.ones(4, bool))[0].tolist())
    """
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr
    np.testing.assert_allclose(
        json.loads(r.stdout.strip().splitlines()[-1]), run.predict(x[:4], episode_start=starts[:4])[0]
    )


@pytest.mark.ray
def test_a_tampered_rllib_agent_zip_is_refused(rllib_run, tmp_path):
    store = tmp_path / "store"
    store.mkdir()
    agents.ship(str(rllib_run), "rl-tiny", dest=str(store))
    z = store / "rl-tiny.zip"
    good = z.read_bytes()
    with zipfile.ZipFile(z, "a") as f:
        f.writestr("class_and_ctor_args.pkl", b"\x80\x04N.")
    with pytest.raises(RecordError, match="holds only"):
        agents.load_agent_from(store, "rl-tiny")
    z.write_bytes(b"not a zip")
    with pytest.raises(RecordError, match="not a readable zip"):
        agents.load_agent_from(store, "rl-tiny")
    z.write_bytes(good)
    assert agents.load_agent_from(store, "rl-tiny").predict(np.zeros((1, 8), np.float32))[0].shape == (1, 2)
