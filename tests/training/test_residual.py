"""Residual agents (training/residual.py): the law plus a learned correction, in training and deployment."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import radar_avoid_gym  # noqa: E402,F401
from radar_avoid_gym.baselines import make_policy  # noqa: E402
from radar_avoid_gym.evaluation import evaluate  # noqa: E402
from radar_avoid_gym.training import train  # noqa: E402
from radar_avoid_gym.training.agents import load_run  # noqa: E402
from radar_avoid_gym.training.envs import make_vec  # noqa: E402
from radar_avoid_gym.training.residual import ResidualCombiner, ResidualSpec, saturate_rows  # noqa: E402


@pytest.mark.parametrize(
    "law, scale, match",
    [
        ("nope", 0.5, "residual law"),
        ("turn", 0.0, "scale"),
        ("turn", 2.5, "scale"),
        ("turn", float("nan"), "scale"),
        ("turn", True, "scale"),
    ],
)
def test_spec_refuses_bad_input(law, scale, match):
    with pytest.raises(ValueError, match=match):
        ResidualSpec(law, scale)


def test_spec_from_meta():
    assert ResidualSpec.from_meta(None) is None
    assert ResidualSpec.from_meta({"law": "turn", "scale": 0.25}) == ResidualSpec("turn", 0.25)
    with pytest.raises(ValueError, match="residual entry"):
        ResidualSpec.from_meta({"law": "turn", "gain": 1.0})


def test_saturate_rows_keeps_short_rows_and_caps_long_ones():
    a = np.array([[0.3, 0.4], [3.0, 4.0], [np.nan, 1.0]])
    out = saturate_rows(a)
    assert np.allclose(out[0], [0.3, 0.4])
    assert np.isclose(np.linalg.norm(out[1]), 1.0) and np.allclose(out[1] / np.linalg.norm(out[1]), [0.6, 0.8])
    assert np.allclose(out[2], [0.0, 1.0])


def _trajectory_obs(env_id: str, law: str, kw: dict, seed: int, n: int) -> np.ndarray:
    env = gym.make(env_id, **kw)
    pol = make_policy(law, env, seed=0)
    obs, _ = env.reset(seed=seed)
    out, state, start = [], None, True
    for _ in range(n):
        out.append(obs)
        a, state = pol.predict(obs, state=state, episode_start=np.array([start]))
        start = False
        obs, _, te, tr, _ = env.step(a)
        if te or tr:
            break
    return np.array(out)


@pytest.mark.parametrize(
    "env_id, law, kw",
    [
        ("RadarAvoid3D-v0", "climb", {"field": "village"}),
        ("RadarAvoid2D-v0", "safe", {"field": "forest", "density": 0.06}),
    ],
)
def test_zero_residual_is_the_law_and_keeps_its_state_per_row(env_id, law, kw):
    """A zero correction gives the law's own command, row by row, with its recurrent state per row."""
    obs = _trajectory_obs(env_id, law, kw, seed=3, n=200)
    env = gym.make(env_id, **kw)
    comb = ResidualCombiner.for_env(ResidualSpec(law, 0.5), env)
    ref = make_policy(law, env, seed=0)
    zero = np.zeros((2, env.action_space.shape[0]))
    state = None
    for t in range(len(obs)):
        rows = np.stack([obs[t], obs[t]])  # two rows: same history, independent states
        start = np.array([t == 0, t == 0])
        got = comb(rows, zero, start)
        want, state = ref.predict(obs[t][None], state=state, episode_start=start[:1])
        assert np.allclose(got, np.repeat(want, 2, axis=0), atol=1e-6)
    # a restart of row 1 resets only its state: it then acts as at an episode start
    got = comb(np.stack([obs[-1], obs[0]]), zero, np.array([False, True]))
    first, _ = make_policy(law, env, seed=0).predict(obs[0][None], episode_start=np.array([True]))
    assert np.allclose(got[1], first[0], atol=1e-6)


def test_correction_adds_scaled_and_saturates():
    env = gym.make("RadarAvoid2D-v0")
    obs, _ = env.reset(seed=0)
    spec = ResidualSpec("nominal", 0.25)
    comb = ResidualCombiner.for_env(spec, env)
    base, _ = make_policy("nominal", env).predict(obs[None])
    r = np.array([[0.4, -1.0]])
    want = saturate_rows(base + 0.25 * r)
    assert np.allclose(comb(obs[None], r), want, atol=1e-6)
    big = comb(obs[None], np.array([[50.0, np.nan]]))  # clipped to [-1, 1], NaN as 0, then saturated
    assert np.allclose(big, saturate_rows(base + 0.25 * np.array([[1.0, 0.0]])), atol=1e-6)
    assert np.linalg.norm(comb(obs[None], np.ones((1, 2)))) <= 1.0 + 1e-6


def test_vec_residual_with_zero_actions_flies_the_law():
    """Under the wrapper, a zero policy reproduces the law's closed-loop episode."""
    kw = {"field": "village", "max_episode_steps": 300}
    venv, _ = make_vec("RadarAvoid3D-v0", 1, 7, kw, residual=ResidualSpec("climb"), native=False)
    obs = [venv.reset()[0]]
    for _ in range(299):
        o, _, d, _ = venv.step(np.zeros((1, 3), dtype=np.float32))
        if d[0]:
            break
        obs.append(o[0])
    ref = _trajectory_obs("RadarAvoid3D-v0", "climb", kw, seed=7, n=len(obs))
    assert len(ref) == len(obs) and np.allclose(np.array(obs), ref, atol=1e-6)


def test_tiny_residual_training_on_the_3d_distribution_and_deployment(tmp_path):
    kw = {"field_mix": "suite3d", "max_episode_steps": 40}
    meta = train.train(
        "ppo",
        "RadarAvoid3D-v0",
        out=str(tmp_path / "r"),
        timesteps=128,
        seed=0,
        env_kwargs=kw,
        n_envs=2,
        frame_stack=2,
        residual="turn",
        residual_scale=0.5,
        curriculum=False,
        native=False,
        hyperparams={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
        progress_bar=False,
        tensorboard=False,
        eval_freq=64,
        eval_episodes=2,
        checkpoint_freq=64,
    )
    saved = json.loads((tmp_path / "r" / "train_meta.json").read_text())
    assert saved["residual"] == {"law": "turn", "scale": 0.5} == meta["residual"]
    assert saved["field_mix"]["name"] == "suite3d" and saved["field_mix"]["episodes"] >= 1
    pol = load_run(str(tmp_path / "r"))
    assert pol.residual == ResidualSpec("turn", 0.5)
    # the deployed policy is the law plus the model's scaled (clipped) action, row by row
    env = gym.make("RadarAvoid3D-v0", field="mixed")
    obs = np.stack([env.reset(seed=s)[0] for s in (0, 1, 2)])
    got, _ = pol.predict(obs, episode_start=np.ones(3, dtype=bool))
    pol.reset()
    x = pol._stacked(obs, np.ones(3, dtype=bool))
    raw, _ = pol.model.predict(pol.vecnormalize.normalize_obs(x).astype(np.float32), deterministic=True)
    law, _ = make_policy("turn", env).predict(obs)
    assert np.allclose(got, saturate_rows(law + 0.5 * np.clip(raw, -1, 1)), atol=1e-5)
    # and it runs in the batched evaluation harness
    rows = evaluate(pol, "RadarAvoid3D-v0", {"field": "mixed", "max_episode_steps": 30}, seeds=[0, 1], num_envs=2)
    assert len(rows) == 2


def test_cli_residual_flag_is_validated(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        train.main(
            [
                "--algo",
                "ppo",
                "--env",
                "RadarAvoid2D-v0",
                "--out",
                str(tmp_path / "x"),
                "--residual",
                "climb",
                "--timesteps",
                "64",
            ]
        )
    assert e.value.code == 2
    assert "climb" in capsys.readouterr().err


def test_rllib_backend_refuses_a_residual(tmp_path, capsys):
    rc = train.main(
        [
            "--algo",
            "ppo",
            "--env",
            "RadarAvoid3D-v0",
            "--out",
            str(tmp_path / "x"),
            "--backend",
            "rllib",
            "--residual",
            "turn",
            "--timesteps",
            "64",
        ]
    )
    assert rc == 2 and "--residual not supported with --backend rllib" in capsys.readouterr().err
