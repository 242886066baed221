"""Short runs evaluate, resumed off-policy runs keep their replay buffer, and the help texts say what happens."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from radar_avoid_gym.training import checkpoints as ckp  # noqa: E402
from radar_avoid_gym.training import train  # noqa: E402

TINY_2D = {"field": "empty", "start": [0.0, 0.0], "goal": [6.0, 0.0], "max_episode_steps": 60}
QUIET = dict(progress_bar=False, tensorboard=False, env_kwargs=TINY_2D, log=lambda *a: None)


def test_default_eval_freq_scales_to_the_budget():
    assert train.default_eval_freq(20_000, 50_000) == 4_000  # a fifth of a short run
    assert train.default_eval_freq(10_000_000, 50_000) == 50_000  # the YAML's cadence for a long one
    assert train.default_eval_freq(3, 50_000) == 1 and train.default_eval_freq(1000, None) == 200
    plan = train.prepare("ppo", "RadarAvoid2D-v0", out="x", timesteps=20_000, env_kwargs=TINY_2D)
    assert plan["eval_freq"] == 4_000 and plan["warnings"] == []
    plan = train.prepare("ppo", "RadarAvoid2D-v0", out="x", timesteps=20_000, env_kwargs=TINY_2D, eval_freq=50_000)
    assert plan["eval_freq"] == 50_000
    (w,) = plan["warnings"]
    assert "--eval-freq 50,000 exceeds --timesteps 20,000" in w and "never evaluates" in w


@pytest.mark.slow
def test_a_short_run_with_defaults_evaluates_and_leaves_no_work_folder(tmp_path):
    said = []
    meta = train.train(
        "ppo",
        "RadarAvoid2D-v0",
        out=str(tmp_path / "r"),
        timesteps=512,
        n_envs=2,
        eval_episodes=2,
        hyperparams={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
        **dict(QUIET, log=said.append),
    )
    ev = meta["eval"]
    assert ev is not None and len(ev["timesteps"]) >= train.MIN_EVALUATIONS  # every 512 // 5 = 102 steps
    assert (tmp_path / "r" / "best_model.zip").is_file() and (tmp_path / "r" / "eval" / "evaluations.npz").is_file()
    assert not (tmp_path / "r" / "eval" / train.WORK_DIR).exists()
    assert not any("warning" in s for s in said)


@pytest.mark.slow
def test_an_eval_freq_beyond_the_budget_is_warned_and_leaves_no_empty_folder(tmp_path):
    said = []
    meta = train.train(
        "ppo",
        "RadarAvoid2D-v0",
        out=str(tmp_path / "r"),
        timesteps=128,
        n_envs=2,
        eval_freq=10_000,
        eval_episodes=2,
        hyperparams={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
        **dict(QUIET, log=said.append),
    )
    assert meta["eval"] is None
    assert any(s.startswith("warning: --eval-freq 10,000 exceeds --timesteps 128") for s in said), said
    assert not (tmp_path / "r" / "eval").exists()  # neither SB3's work folder nor an empty eval/


class _Capture:
    """An SB3 callback (built lazily) that records the replay buffer as training starts."""

    def __new__(cls, seen: dict):
        from stable_baselines3.common.callbacks import BaseCallback

        class Capture(BaseCallback):
            def _on_training_start(self) -> None:
                rb = self.model.replay_buffer
                seen.update(
                    pos=int(rb.pos),
                    full=bool(rb.full),
                    obs=rb.observations[: rb.pos].copy(),
                    actions=rb.actions[: rb.pos].copy(),
                    rewards=rb.rewards[: rb.pos].copy(),
                )

            def _on_step(self) -> bool:
                return True

        return Capture()


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_a_resumed_off_policy_run_restores_its_replay_buffer(tmp_path, algo):
    out = tmp_path / algo
    common = dict(
        out=str(out),
        n_envs=2,
        eval_freq=10_000,
        eval_episodes=1,
        checkpoint_freq=100,
        hyperparams={
            "learning_starts": 20,
            "batch_size": 16,
            "buffer_size": 1000,
            "train_freq": 1,
            "gradient_steps": 1,
        },
        **QUIET,
    )
    train.train(algo, "RadarAvoid2D-v0", timesteps=120, **common)
    last = max(ckp.candidates(out))
    rec = ckp.inspect(out, last, normalize=False)[0]
    assert rec is not None and rec.replay_buffer is not None and rec.replay_buffer.suffix == ".npz"
    with np.load(rec.replay_buffer, allow_pickle=False) as z:
        saved = {k: z[k] for k in z.files}
    assert int(saved["pos"]) == last // 2 and saved["observations"].shape[:2] == (last // 2, 2)
    seen: dict = {}
    said = []
    train.train(
        algo,
        "RadarAvoid2D-v0",
        timesteps=160,
        resume=True,
        extra_callbacks=[_Capture(seen)],
        **dict(common, log=said.append),
    )
    assert seen["pos"] == int(saved["pos"]) and seen["full"] is bool(saved["full"])
    assert any(f"replay buffer restored: {last:,} transitions" in s for s in said), said
    for k in ("obs", "actions", "rewards"):
        want = saved["observations" if k == "obs" else k]
        np.testing.assert_array_equal(seen[k], want)
        np.testing.assert_array_equal(seen[k][-1], want[-1])  # the last transitions, too


@pytest.mark.slow
def test_a_replay_buffer_of_another_shape_is_refused(tmp_path):
    from stable_baselines3 import SAC

    from radar_avoid_gym.training.envs import make_vec

    venv, _ = make_vec("RadarAvoid2D-v0", 2, 0, TINY_2D)
    small = SAC("MlpPolicy", venv, buffer_size=100, learning_starts=10, device="cpu", seed=0)
    small.learn(20)
    path = ckp.save_replay_buffer(tmp_path / "rb.npz", small)
    assert ckp.load_replay_buffer(path, SAC("MlpPolicy", venv, buffer_size=100, device="cpu", seed=1)) == 20
    with pytest.raises(ValueError, match="write position 10 outside the buffer of 3 rows"):
        ckp.load_replay_buffer(path, SAC("MlpPolicy", venv, buffer_size=6, device="cpu", seed=1))
    v3, _ = make_vec("RadarAvoid3D-v0", 2, 0, {"field": "empty", "start": [0.0, 0.0, 8.0], "goal": [6.0, 0.0, 8.0]})
    with pytest.raises(ValueError, match="'observations' is float32"):  # another observation shape
        ckp.load_replay_buffer(path, SAC("MlpPolicy", v3, buffer_size=100, device="cpu", seed=1))
    venv.close()
    v3.close()


def _help(*args: str) -> str:
    r = subprocess.run([sys.executable, "-m", *args, "--help"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return " ".join(r.stdout.split())


@pytest.mark.slow
def test_help_texts_say_what_happens():
    t = _help("radar_avoid_gym.training.train")
    assert "%%" not in t and "every 10% of the run" in t
    assert "radar_avoid.yml's eval_freq, 50,000, or a fifth of --timesteps" in t
    assert "radar_avoid.yml's eval_episodes, 16" in t
    d = _help("radar_avoid_gym.cli", "demo")
    assert "write a captioned picture of each flight" in d
    a = _help("radar_avoid_gym.training.agents")
    assert "default: ./agents under the current directory" in a
    b = _help("radar_avoid_gym.training.bench")
    s = _help("radar_avoid_gym.training.sweep")
    for text, what in ((t, "run"), (b, "bench"), (s, "sweep")):
        assert f"--resume continue this {what} from its newest complete" in text, what
        assert f"refusing a different {what} (other settings:" in text, what


def test_the_agents_command_writes_under_the_current_directory_by_default(tmp_path, monkeypatch):
    from radar_avoid_gym.training import agents

    got = {}
    monkeypatch.setattr(agents, "ship", lambda run_dir, name, **kw: got.update(kw, run=run_dir) or "x")
    assert agents.main(["some-run", "mine"]) == 0
    assert got["dest"] == agents.DEFAULT_DEST == "agents"
    with pytest.raises(SystemExit):
        agents.main(["some-run", "mine", "--episodes", "-1"])
