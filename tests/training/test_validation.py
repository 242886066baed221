"""Hostile input to training, checkpoints and the command lines: each case is a clear, early, one-line error.

Checkpoint records that lie (a curriculum stage of another run, a removed evaluation history) are
skipped with the reason; size arguments are bounded before anything is built; hyperparameters are
checked by key; a start that failed does not claim its folder; contradictory or unused options
are refused; a budget PPO cannot hit exactly is said and recorded as run.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from radar_avoid_gym.training import checkpoints as ckp  # noqa: E402
from radar_avoid_gym.training import hyperparams_parser as hpp  # noqa: E402
from radar_avoid_gym.training import sweep, train  # noqa: E402
from radar_avoid_gym.training.curriculum import Curriculum  # noqa: E402

ENV = "RadarAvoid2D-v0"
TINY_2D = {"field": "empty", "start": [0.0, 0.0], "goal": [6.0, 0.0], "max_episode_steps": 60}
CURRICULUM_2D = {"start": [0.0, 0.0], "goal": [8.0, 0.0], "max_episode_steps": 60}  # the curriculum sets the density
SMALL = {"n_steps": 32, "batch_size": 32, "n_epochs": 1}
FAST = dict(
    progress_bar=False,
    tensorboard=False,
    eval_freq=64,
    eval_episodes=2,
    checkpoint_freq=64,
    n_envs=2,
    hyperparams=SMALL,
)
CLI = [
    "--algo",
    "ppo",
    "--env",
    ENV,
    "--env-kwargs",
    "field:'empty'",
    "start:[0,0]",
    "goal:[6,0]",
    "max_episode_steps:60",
    "--n-envs",
    "2",
    "--eval-freq",
    "64",
    "--eval-episodes",
    "2",
    "--no-progress",
    "--no-tensorboard",
    "-v",
    "0",
    "--hyperparams",
    "n_steps:32",
    "batch_size:32",
    "n_epochs:1",
]


def one_line_error(capsys, fn, *args) -> str:
    """Run ``fn(*args)``; it must exit with code 2 and print one line ``...: error: ...``; returns that line."""
    capsys.readouterr()
    with pytest.raises(SystemExit) as e:
        fn(*args)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert e.value.code == 2, err
    assert len(lines) == 1 and ": error: " in lines[0] and "Traceback" not in err, err
    return lines[0]


# ----------------------------------------------------------------------------------- 11: checkpoint records
@pytest.fixture(scope="module")
def curriculum_run(tmp_path_factory) -> Path:
    """A run with the curriculum and two checkpoints (64 and 128 steps)."""
    out = tmp_path_factory.mktemp("curriculum")
    train.train(
        "ppo",
        ENV,
        out=str(out),
        timesteps=128,
        seed=0,
        env_kwargs=CURRICULUM_2D,
        curriculum=True,
        log=lambda *a: None,
        **FAST,
    )
    assert ckp.candidates(out) == [128, 64]
    return out


def _edit_record(out: Path, steps: int, edit) -> None:
    p = ckp.paths(out, steps)["record"]
    rec = json.loads(p.read_text())
    edit(rec)
    p.write_text(json.dumps(rec))


def _set_stage(stage):
    return lambda rec: rec["curriculum"].__setitem__("stage", stage)


@pytest.mark.parametrize(
    "edit, reason",
    [
        (_set_stage(99), r"curriculum: 'stage' must be an integer in \[0, 8\], got 99"),
        (_set_stage(-1), r"curriculum: 'stage' must be an integer in \[0, 8\], got -1"),
        (lambda rec: rec.__setitem__("curriculum", "zz"), r"curriculum must be a JSON object, got str"),
        (lambda rec: rec.pop("evaluations"), r"lacks evaluations"),
        (lambda rec: rec["evaluations"]["results"].pop(), r"'results' holds 1 entries for 2 timesteps"),
        (lambda rec: rec.__setitem__("best_mean_reward", float("nan")), r"best_mean_reward"),
        (
            lambda rec: rec.__setitem__("field_mix", {"name": "suite2d"}),
            r"field_mix is set, but this run has no field mix",
        ),
        (lambda rec: rec["files"]["model"].__setitem__("size", "big"), r"files.model: 'size' must be an integer"),
        (lambda rec: rec.__setitem__("steps", 64), r"'steps' must be an integer in \[128, 128\], got 64"),
    ],
)
def test_a_bad_record_is_skipped_with_its_reason_and_the_previous_checkpoint_resumes(
    tmp_path, curriculum_run, edit, reason
):
    out = tmp_path / "run"
    shutil.copytree(curriculum_run, out)
    before = json.loads(ckp.paths(out, 64)["record"].read_text())
    _edit_record(out, 128, edit)
    ck, why = ckp.inspect(
        out,
        128,
        normalize=True,
        shape=ckp.RunShape(Curriculum.from_config(train.load_extras(ENV)["curriculum"]).stages),
    )
    assert ck is None and why.startswith("rl_model_128_steps.json") and len(why.splitlines()) == 1
    said: list[str] = []
    m = train.train(
        "ppo",
        ENV,
        out=str(out),
        timesteps=192,
        seed=0,
        env_kwargs=CURRICULUM_2D,
        curriculum=True,
        resume=True,
        log=said.append,
        **FAST,
    )
    import re

    assert any(s.startswith("skipping checkpoint at 128 steps: ") and re.search(reason, s) for s in said), said
    assert m["resumed_from"] == 64 and m["timesteps"] == 192
    assert 0 <= m["curriculum"]["stage"] < len(m["curriculum"]["stages"])
    # the evaluation history continues from the checkpoint's, never restarted
    assert m["eval"]["timesteps"][: len(before["evaluations"]["timesteps"])] == before["evaluations"]["timesteps"]
    assert m["eval"]["timesteps"] == [64, 128, 192]


def test_no_valid_record_is_a_one_line_cli_error_naming_each_reason(tmp_path, curriculum_run, capsys):
    out = tmp_path / "run"
    shutil.copytree(curriculum_run, out)
    _edit_record(out, 128, _set_stage(99))
    _edit_record(out, 64, lambda rec: rec.__setitem__("curriculum", "zz"))
    argv = [
        "--algo",
        "ppo",
        "--env",
        ENV,
        "--env-kwargs",
        "start:[0,0]",
        "goal:[8,0]",
        "max_episode_steps:60",
        "--curriculum",
        "--n-envs",
        "2",
        "--eval-freq",
        "64",
        "--eval-episodes",
        "2",
        "--checkpoint-freq",
        "64",
        "--no-progress",
        "--no-tensorboard",
        "-v",
        "0",
        "--hyperparams",
        "n_steps:32",
        "batch_size:32",
        "n_epochs:1",
        "--timesteps",
        "192",
        "--resume",
        "--out",
        str(out),
    ]
    line = one_line_error(capsys, train.main, argv)
    assert "128 steps: rl_model_128_steps.json: curriculum: 'stage' must be an integer in [0, 8], got 99" in line
    assert "64 steps: rl_model_64_steps.json: curriculum must be a JSON object, got str" in line


def test_curriculum_restore_refuses_a_stage_out_of_range():
    cur = Curriculum([{"density": 0.01}, {"density": 0.02}])
    cur.restore({"stage": 1})
    assert cur.stage == 1 and cur.options == {"density": 0.02}
    for state in ({"stage": 2}, {"stage": -1}, {"stage": "1"}, {"stage": True}, "zz", None, {}):
        with pytest.raises(ValueError, match="curriculum"):
            cur.restore(state)
        assert cur.stage == 1
    for cfg in (
        {"stages": []},
        {"stages": "abc"},
        {"stages": [1]},
        {"stages": [{}], "threshold": float("nan")},
        {"stages": [{}], "threshold": 2},
        {"stages": [{}], "extra": 1},
    ):
        with pytest.raises(ValueError, match="curriculum"):
            Curriculum.from_config(cfg)


# ----------------------------------------------------------------------------------- 13: sizes before allocating
@pytest.mark.parametrize(
    "option, value, needle",
    [
        ("--n-envs", "1000000", "argument --n-envs: expected an integer in [1, 4096], got '1000000'"),
        ("--eval-episodes", "1000000", "argument --eval-episodes: expected an integer in [1, 10000]"),
        ("--timesteps", "100000000000", "argument --timesteps: expected an integer in [1, 10_000_000_000]"),
        ("--checkpoint-freq", "1e11", "argument --checkpoint-freq: expected an integer in [1, 10_000_000_000]"),
        ("--eval-freq", "0", "argument --eval-freq: expected an integer in [1, 10_000_000_000]"),
        ("--seed", "-1", "argument --seed: expected an integer in [0, 2_147_483_647]"),
        ("--frame-stack", "-1", "argument --frame-stack: expected an integer in [0, 64], got '-1'"),
        ("-v", "7", "argument -v/--verbose: expected an integer in [0, 2], got '7'"),
        ("--residual-scale", "nan", "argument --residual-scale: expected a number in (0, 2], got 'nan'"),
        ("--num-env-runners", "-1", "argument --num-env-runners: expected an integer in [0, 1024]"),
    ],
)
def test_size_arguments_are_bounded_before_anything_is_built(tmp_path, capsys, monkeypatch, option, value, needle):
    monkeypatch.setattr("radar_avoid_gym.training.envs.make_vec", lambda *a, **k: pytest.fail("make_vec called"))
    line = one_line_error(capsys, train.main, [*CLI, "--out", str(tmp_path / "run"), option, value])
    assert needle in line
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "kw, needle",
    [
        ({"n_envs": 10**6}, r"n_envs must be an integer in \[1, 4096\], got 1000000"),
        ({"eval_episodes": 10**6}, r"eval_episodes must be an integer in \[1, 10000\]"),
        ({"timesteps": 10**11}, r"timesteps must be an integer in \[1, 10_000_000_000\]"),
        ({"checkpoint_freq": 0}, r"checkpoint_freq must be an integer in \[1, 10_000_000_000\], got 0"),
        ({"frame_stack": -1}, r"frame_stack must be an integer in \[0, 64\], got -1"),
        ({"seed": -5}, r"seed must be an integer in \[0, 2_147_483_647\], got -5"),
        ({"verbose": 7}, r"verbose must be an integer in \[0, 2\], got 7"),
        ({"n_envs": 4096, "hyperparams": {"n_steps": 4096}}, r"n_steps x n_envs = 4096 x 4096 = 16,777,216"),
        ({"hyperparams": {"n_steps": 1}, "n_envs": 1}, r"it must be in \[2, 4,194,304\]"),
    ],
)
def test_train_bounds_sizes_before_writing(tmp_path, monkeypatch, kw, needle):
    monkeypatch.setattr("radar_avoid_gym.training.envs.make_vec", lambda *a, **k: pytest.fail("make_vec called"))
    args = {**dict(FAST, log=lambda *a: None), **kw}
    with pytest.raises(ValueError, match=needle):
        train.train(
            "ppo",
            ENV,
            out=str(tmp_path / "run"),
            timesteps=kw.pop("timesteps", 64),
            env_kwargs=TINY_2D,
            **{k: v for k, v in args.items() if k != "timesteps"},
        )
    assert not (tmp_path / "run").exists()


# ----------------------------------------------------------------------------------- 14: hyperparameters, YAML
@pytest.mark.parametrize(
    "item, needle",
    [
        (
            "learning_rate:nan",
            "hyperparameter 'learning_rate' must be a finite number > 0 or lin_<x> with x > 0, got 'nan'",
        ),
        ("learning_rate:0", "hyperparameter 'learning_rate' must be a finite number > 0"),
        ("n_steps:0", "hyperparameter 'n_steps' must be an integer in [1, 1_048_576], got 0"),
        ("batch_size:-1", "hyperparameter 'batch_size' must be an integer in [2, 1_048_576], got -1"),
        ("batch_size:1", "hyperparameter 'batch_size' must be an integer in [2, 1_048_576], got 1"),
        ("gamma:2", "hyperparameter 'gamma' must be a finite number in (0, 1], got 2"),
        ("gae_lambda:-0.1", "hyperparameter 'gae_lambda' must be a finite number in [0, 1], got -0.1"),
        (
            "clip_range:lin_-1",
            "hyperparameter 'clip_range' must be a finite number > 0 or lin_<x> with x > 0, got lin_-1",
        ),
        ("clip_range:0", "hyperparameter 'clip_range' must be a finite number > 0"),
        ("ent_coef:-1", "hyperparameter 'ent_coef' must be a finite number >= 0"),
        ("n_epochs:0", "hyperparameter 'n_epochs' must be an integer in [1, 10000], got 0"),
        (
            "policy_kwargs:dict(net_arch=[100000000])",
            "hyperparameter 'policy_kwargs.net_arch' must be an integer in [1, 4096]",
        ),
        ("policy_kwargs:dict(net_arch=[8,8,8,8,8,8,8,8,8,8,8,8,8,8,8,8,8])", "a list of at most 16 layer sizes"),
        ("policy_kwargs:dict(net_arch=dict(pi=[64],vf=[0]))", "hyperparameter 'policy_kwargs.net_arch.vf' must be"),
        ("policy_kwargs:dict(net_arch=[4096]*16)", "'[4096] * 16' is not allowed"),
        (
            "policy_kwargs:dict(net_arch=[4096,4096,4096,4096,4096])",
            "hold 67,108,864 weights between them; at most 50,331,648",
        ),
        ("policy_kwargs:dict(nope=1)", "hyperparameter 'policy_kwargs': unknown key(s) 'nope'"),
        (
            "normalize:{'norm_obs':True,'clip_obs':-1}",
            "hyperparameter 'normalize.clip_obs' must be a finite number > 0",
        ),
        ("n_envs:1000000", "hyperparameter 'n_envs' must be an integer in [1, 4096]"),
        ("frame_stack:-3", "hyperparameter 'frame_stack' must be an integer in [0, 64]"),
        ("callback:my.Callback", "hyperparameter 'callback' is not applied by radar-avoid train"),
        ("env_wrapper:gymnasium.wrappers.TimeLimit", "hyperparameter 'env_wrapper' must be"),
        ("noise_type:ornstein-uhlenbeck", "hyperparameter 'noise_type' must be one of normal"),
        ("seed:3", "hyperparameter 'seed' is set by radar-avoid train itself"),
        ("buffer_size:1000", "hyperparameter(s) 'buffer_size' are not arguments of PPO"),
        ("policy:CnnPolicy", "hyperparameter 'policy' must be one of MlpPolicy for ppo"),
    ],
)
def test_hyperparameters_are_checked_by_key_in_one_line(tmp_path, capsys, item, needle):
    line = one_line_error(capsys, train.main, [*CLI, item, "--out", str(tmp_path / "run"), "--timesteps", "64"])
    assert needle in line
    assert not (tmp_path / "run").exists()


def test_make_vec_bounds_its_sizes_before_building_an_env(monkeypatch):
    from radar_avoid_gym.training import envs

    monkeypatch.setattr(envs, "env_info", lambda *a, **k: pytest.fail("an env was built"))
    for kw, needle in (
        ({"n_envs": 10**6}, r"n_envs must be an integer in \[1, 4096\], got 1000000"),
        ({"n_envs": 0}, r"n_envs must be an integer in \[1, 4096\], got 0"),
        ({"n_envs": 2, "frame_stack": -1}, r"frame_stack must be an integer in \[0, 64\], got -1"),
    ):
        n = kw.pop("n_envs")
        with pytest.raises(ValueError, match=needle):
            envs.make_vec(ENV, n, 0, TINY_2D, **kw)


def test_hyperparameter_ranges_accept_the_shipped_files():
    for algo in train.ALGOS:
        for env_id in ("RadarAvoid2D-v0", "RadarAvoid3D-v0"):
            hp = hpp.check_hyperparams(hpp.parse_hyperparams(train.load_hyperparams(algo, env_id)), algo)
            assert hp["gamma"] == pytest.approx(0.99)
            train.prepare(algo, env_id, out="-")  # every check of the shipped configuration passes
    from radar_avoid_gym.training import rllib_backend

    for env_id in ("RadarAvoid2D-v0", "RadarAvoid3D-v0"):
        assert hpp.check_rllib_hyperparams(rllib_backend.load_hyperparams(env_id))["gamma"] == pytest.approx(0.99)


@pytest.mark.parametrize(
    "hp, needle",
    [
        ({"gamma": 2}, r"'gamma' must be a finite number in \(0, 1\], got 2"),
        ({"lr": float("nan")}, r"'lr' must be a finite number > 0, got nan"),
        ({"lr": [[0, 1e-3], [1000, -1]]}, r"'lr' must be a finite number > 0, got -1"),
        ({"lambda_": 1.5}, r"'lambda_' must be a finite number in \[0, 1\]"),
        ({"fcnet_hiddens": [10**6]}, r"'fcnet_hiddens' must be an integer in \[1, 4096\]"),
        ({"minibatch_size": 0}, r"'minibatch_size' must be an integer in \[1, 1_048_576\], got 0"),
        ({"num_epochs": -1}, r"'num_epochs' must be an integer in \[1, 10000\]"),
        ({"clip_param": 0}, r"'clip_param' must be a finite number > 0"),
        ({"fcnet_activation": "os.system"}, r"'fcnet_activation' must be one of tanh"),
    ],
)
def test_rllib_hyperparameters_get_the_same_ranges(hp, needle):
    with pytest.raises(ValueError, match=needle):
        hpp.check_rllib_hyperparams(hp)


def test_rllib_backend_hyperparameters_are_checked_before_ray(tmp_path, capsys):
    argv = [
        "--backend",
        "rllib",
        "--algo",
        "ppo",
        "--env",
        ENV,
        "--out",
        str(tmp_path / "r"),
        "--hyperparams",
        "gamma:2",
    ]
    assert "hyperparameter 'gamma' must be a finite number in (0, 1], got 2" in one_line_error(
        capsys, train.validate_args, argv
    )


@pytest.mark.parametrize(
    "text, needle",
    [
        ("RadarAvoid2D-v0: {n_steps: [\n", "is not valid YAML"),
        (
            "RadarAvoid2D-v0: !!python/object/apply:os.system ['touch pwned']\n",
            "is not valid YAML (could not determine a constructor",
        ),
        ("RadarAvoid2D-v0: !custom {}\n", "is not valid YAML"),
        ("- a\n- b\n", "expected a mapping of env ids"),
        ("RadarAvoid2D-v0: 3\n", "the entry of RadarAvoid2D-v0 must be a mapping"),
        (
            "a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
            "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
            "e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d, *d]\nf: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e, *e]\n"
            "RadarAvoid2D-v0: {n_steps: 32}\n",
            "holds more than 200,000 values",
        ),
        ("RadarAvoid2D-v0: " + "[" * 100 + "]" * 100 + "\n", "nested deeper than 64 levels"),
        ("RadarAvoid2D-v0: {n_steps: 2023-01-01}\n", "hyperparameter 'n_steps': a date value is not allowed"),
    ],
)
def test_a_broken_conf_file_is_one_line_naming_the_file(tmp_path, capsys, text, needle):
    conf = tmp_path / "conf.yml"
    conf.write_text(text)
    line = one_line_error(capsys, train.main, [*CLI[:-4], "--out", str(tmp_path / "run"), "--conf-file", str(conf)])
    assert needle in line
    if "YAML" in needle:
        assert f"--conf-file {str(conf)!r}" in line
    assert not (tmp_path / "pwned").exists() and not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "text, needle",
    [
        ("name: s\ntrain: {algo: ppo\n", "is not valid YAML"),
        ("name: !!python/name:os.system\ntrain: {}\n", "is not valid YAML (could not determine a constructor"),
    ],
)
def test_a_broken_sweep_file_is_one_line_naming_the_file(tmp_path, capsys, text, needle):
    f = tmp_path / "s.yml"
    f.write_text(text)
    line = one_line_error(capsys, sweep.validate_args, [str(f)])
    assert needle in line and f"sweep file {str(f)!r}" in line


BASE = {"name": "s", "train": {"algo": "ppo", "env_id": ENV, "timesteps": 100}}


@pytest.mark.parametrize(
    "over, needle",
    [
        ({"num_samples": 10**9}, r"num_samples must be an integer in \[1, 10000\]"),
        ({"max_concurrent": 10**9}, r"max_concurrent must be an integer in \[1, 1024\]"),
        ({"cpus_per_trial": float("nan")}, r"cpus_per_trial must be a number in \(0, 1024\], got nan"),
        ({"cpus_per_trial": float("inf")}, r"cpus_per_trial must be a number in \(0, 1024\], got inf"),
        ({"search_seed": -1}, r"search_seed must be an integer in \[0, 4_294_967_295\]"),
        ({"heldout": {"episodes": 10**9}}, r"heldout.episodes must be an integer in \[1, 10000\]"),
        (
            {"train": {**BASE["train"], "timesteps": 0}},
            r"train.timesteps must be an integer in \[1, 10_000_000_000\], got 0",
        ),
        ({"train": {**BASE["train"], "n_envs": 10**6}}, r"train.n_envs must be an integer in \[1, 4096\]"),
        ({"train": {**BASE["train"], "eval_episodes": -3}}, r"train.eval_episodes must be an integer in \[1, 10000\]"),
        (
            {"train": {**BASE["train"], "hyperparams": {"gamma": 2}}},
            r"train.hyperparams: hyperparameter 'gamma' must be",
        ),
        (
            {"search": {"hyperparams.gamma": {"grid": [0.9, 2]}}},
            r"search.hyperparams.gamma.grid: hyperparameter 'gamma'",
        ),
        ({"search": {"hyperparams.learning_rate": {"uniform": [0.0, float("inf")]}}}, r"low < high"),
        ({"search": {"n_envs": {"randint": [1, 10**6]}}}, r"search.n_envs.randint must be an integer in \[1, 4096\]"),
        ({"search": {"seed": {"grid": list(range(1001))}}}, r"at most 1000 values"),
        (
            {"search": {"seed": {"grid": list(range(200))}, "n_envs": {"grid": list(range(1, 101))}}},
            r"the sweep has 20,000 trials",
        ),
        ({"train": {**BASE["train"], "algo": "dqn"}}, r"train.algo: unknown algo 'dqn'"),
        ({"train": {**BASE["train"], "shield": "yes"}}, r"train.shield must be true or false"),
    ],
)
def test_sweep_file_sizes_and_values_are_bounded(over, needle):
    with pytest.raises(ValueError, match=needle):
        sweep.SweepSpec.from_dict({**BASE, **over}, "t.yml")


# ----------------------------------------------------------------------------------- 15: failed starts
class _Crash(RuntimeError):
    pass


def _crash_on_first_step():
    from stable_baselines3.common.callbacks import BaseCallback

    class Crash(BaseCallback):
        def _on_step(self) -> bool:
            raise _Crash("boom")

    return Crash()


def test_a_start_that_failed_before_its_first_checkpoint_does_not_claim_the_folder(tmp_path, capsys):
    out = tmp_path / "run"
    with pytest.raises(_Crash):
        train.train(
            "ppo",
            ENV,
            out=str(out),
            timesteps=64,
            seed=0,
            env_kwargs=TINY_2D,
            extra_callbacks=[_crash_on_first_step()],
            log=lambda *a: None,
            **FAST,
        )
    assert (out / "run.json").exists() and not ckp.candidates(out) and not ckp.owns_folder(out)
    # --resume there: nothing to resume (not "holds a different run")
    line = one_line_error(capsys, train.main, [*CLI, "--out", str(out), "--timesteps", "64", "--seed", "1", "--resume"])
    assert "nothing to resume" in line
    # the corrected command (another seed) takes the folder over, and says so
    said: list[str] = []
    m = train.train("ppo", ENV, out=str(out), timesteps=64, seed=1, env_kwargs=TINY_2D, log=said.append, **FAST)
    assert m["seed"] == 1 and m["timesteps"] == 64 and len(m["sessions"]) == 1
    assert any(
        s.startswith(f"taking over {out}: the run there never wrote a checkpoint") and "run.json" in s for s in said
    ), said
    assert ckp.read_identity(out)["seed"] == 1
    # once it has a checkpoint the folder is owned: another run is refused again
    with pytest.raises(ckp.RunMismatchError, match="seed"):
        train.train("ppo", ENV, out=str(out), timesteps=64, seed=2, env_kwargs=TINY_2D, log=lambda *a: None, **FAST)


def test_a_malformed_run_json_of_an_owned_folder_is_a_clear_refusal(tmp_path):
    out = tmp_path / "run"
    train.train("ppo", ENV, out=str(out), timesteps=64, seed=0, env_kwargs=TINY_2D, log=lambda *a: None, **FAST)
    ident = ckp.read_identity(out)
    for text, needle in (
        ("[1]", "must be a JSON object"),
        ("{", "not valid JSON"),
        ('{"format": "x", "identity": {}}', "'format' must be"),
        ('{"format": "radar-avoid-gym/run/1", "identity": 3}', "'identity' must be a JSON object"),
    ):
        (out / "run.json").write_text(text)
        with pytest.raises(ckp.RunMismatchError, match="whose run.json cannot be used .*" + needle):
            ckp.check_identity(out, ident, resume=True, force=False)


# ----------------------------------------------------------------------------------- silent accepts
def test_resume_and_force_together_are_refused_and_nothing_is_removed(tmp_path, capsys):
    out = tmp_path / "run"
    train.train("ppo", ENV, out=str(out), timesteps=64, seed=0, env_kwargs=TINY_2D, log=lambda *a: None, **FAST)
    files = sorted(p.name for p in out.rglob("*"))
    line = one_line_error(capsys, train.main, [*CLI, "--out", str(out), "--timesteps", "64", "--resume", "--force"])
    assert "argument --force: not allowed with argument --resume" in line
    with pytest.raises(ValueError, match="resume and force contradict each other"):
        train.train("ppo", ENV, out=str(out), timesteps=64, env_kwargs=TINY_2D, resume=True, force=True, **FAST)
    with pytest.raises(ValueError, match="resume and force contradict each other"):
        ckp.check_identity(out, {}, resume=True, force=True)
    assert sorted(p.name for p in out.rglob("*")) == files


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--ray", "nowhere:1"], "--ray is for --backend rllib only"),
        (["--num-env-runners", "2"], "--num-env-runners is for --backend rllib only"),
        (["--num-env-runners", "0"], "--num-env-runners is for --backend rllib only"),
        (["--rllib-sync"], "--rllib-sync is for --backend rllib only"),
        (["--ray", "auto", "--rllib-sync"], "--ray, --rllib-sync are for --backend rllib only"),
        (["--out", ""], "--out must name a folder"),
        (["--env-kwargs", ":3"], "--env-kwargs expects key:value with a name before the colon"),
        (["--hyperparams", "gamma"], "--hyperparams expects key:value"),
        (["--residual", "climb"], "climb"),
        (["--residual", "nosuchlaw"], "residual law 'nosuchlaw' is unknown"),
        (["--env-kwargs", "density:nan"], "density"),
        (["--env-kwargs", "field_mix:'nosuchmix'"], "unknown field mix 'nosuchmix'"),
    ],
)
def test_unused_or_contradictory_options_are_errors(tmp_path, capsys, extra, needle):
    argv = [*CLI, "--out", str(tmp_path / "run"), "--timesteps", "64", *extra]
    assert needle in one_line_error(capsys, train.main, argv)
    assert not (tmp_path / "run").exists()


def test_a_budget_ppo_cannot_hit_exactly_is_said_and_recorded_as_run(tmp_path, capsys):
    # n_steps 32 x n_envs 2 = 64 env steps per rollout: 100 steps asked, 128 run (SB3's learn() semantics)
    assert train.main([*CLI, "--out", str(tmp_path / "run"), "--timesteps", "100", "--checkpoint-freq", "64"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == (
        "ppo collects 64 env steps per round (n_steps 32 x n_envs 2) and, as SB3's learn() does, runs "
        "whole rounds: this session runs to 128 steps for --timesteps 100 (train_meta.json records "
        "both: timesteps 128, target_timesteps 100)"
    )
    summary = json.loads(out[-1])
    assert (summary["timesteps"], summary["target_timesteps"]) == (128, 100)
    meta = json.loads((tmp_path / "run" / "train_meta.json").read_text())
    assert (meta["timesteps"], meta["target_timesteps"]) == (128, 100)
    # a budget that is a whole number of rollouts is not remarked upon
    said: list[str] = []
    train.train("ppo", ENV, out=str(tmp_path / "exact"), timesteps=128, env_kwargs=TINY_2D, log=said.append, **FAST)
    assert not any("per round" in s for s in said)


def test_a_budget_below_one_rollout_is_refused_before_anything_is_built(tmp_path, capsys):
    # the default n_steps 2048 x n_envs 2: --timesteps 64 would run 4,096 steps
    argv = [a for a in CLI if a not in ("n_steps:32",)] + ["--out", str(tmp_path / "run"), "--timesteps", "64"]
    line = one_line_error(capsys, train.main, argv)
    assert "--timesteps 64 is less than one rollout" in line and ">= " in line
    assert not (tmp_path / "run").exists()


def test_sessions_json_that_is_damaged_never_stops_a_resume(tmp_path):
    out = tmp_path / "run"
    train.train("ppo", ENV, out=str(out), timesteps=64, seed=0, env_kwargs=TINY_2D, log=lambda *a: None, **FAST)
    good = ckp.read_sessions(out)
    assert len(good) == 1
    (out / "sessions.json").write_text(json.dumps([good[0], {"wall_s": "x"}, 3, dict(good[0], wall_s=float("nan"))]))
    said: list[str] = []
    assert ckp.read_sessions(out, said.append) == good
    assert len(said) == 3 and all(s.startswith("ignoring sessions.json entry") for s in said)
    (out / "sessions.json").write_text("{")
    said.clear()
    assert ckp.read_sessions(out, said.append) == [] and "not valid JSON" in said[0]
    m = train.train(
        "ppo", ENV, out=str(out), timesteps=128, seed=0, env_kwargs=TINY_2D, resume=True, log=said.append, **FAST
    )
    assert m["timesteps"] == 128 and len(m["sessions"]) == 1


# ----------------------------------------------------------------------------------- the other subcommands
@pytest.mark.parametrize(
    "argv, needle",
    [
        (["demo", "--seed", "99999999999"], "argument --seed: expected an integer in [0, 4_294_967_295]"),
        (["demo", "--scenario-2d", "paper-fig8"], "unknown 2D scenario 'paper-fig8'"),
        (["demo", "--out", ""], "argument --out: expected a folder name"),
        (["figures", "--seeds", "1000000000"], "argument --seeds: expected an integer in [1, 10000]"),
        (["figures", "--workers", "100000"], "argument --workers: expected an integer in [1, 256]"),
        (["figures", "--workers", "0"], "argument --workers: expected an integer in [1, 256]"),
        (["ablation", "--timesteps", "1e12"], "argument --timesteps: expected an integer in [1, 10_000_000_000]"),
        (["sweep", "nowhere.yml"], "sweep file 'nowhere.yml' does not exist"),
        (["sweep", "s.yml", "--ray", " "], "--ray: give an address"),
    ],
)
def test_every_subcommand_gives_one_line_errors(tmp_path, monkeypatch, capsys, argv, needle):
    from radar_avoid_gym import cli

    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.yml").write_text("name: s\ntrain: {algo: ppo, env_id: RadarAvoid2D-v0}\n")
    assert needle in one_line_error(capsys, cli.main, argv)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yml"]  # nothing was written
