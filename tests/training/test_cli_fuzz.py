"""Property-based fuzz of the command lines of train, sweep, ablation and the ``radar-avoid`` dispatcher.

Random argv lists from each parser's real options with junk values (negative, huge, NaN, inf,
empty, unicode, options as values) go through the subcommand's ``validate_args``: the parsing
plus every check that runs before training, which trains nothing and writes nothing. Each case
either passes or exits with code 2 and one line ``...: error: ...``; any other exception fails.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import pytest

yaml = pytest.importorskip("yaml")

pytest.importorskip("stable_baselines3")
from hypothesis import HealthCheck, event, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from radar_avoid_gym import cli  # noqa: E402
from radar_avoid_gym.training import ablation, sweep, train  # noqa: E402

SETTINGS = settings(
    max_examples=80,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large],
)

JUNK_WORDS = [
    "-1",
    "0",
    "1",
    "2",
    "7",
    "64",
    "4096",
    "4097",
    "1000000",
    "1e3",
    "1e400",
    "-1e400",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "10000000000",
    "10000000001",
    "99999999999999999999999",
    "",
    " ",
    "0x10",
    "1_000",
    "١٢",
    "é",
    "💥",
    "\u202e",
    "ppo",
    "sac",
    "RadarAvoid2D-v0",
    "RadarAvoid3D-v0",
    "turn",
    "climb",
    "auto",
    "local",
    "nowhere:1",
    "a:b",
    "--out",
    "-v",
    "true",
    "None",
    "[]",
    "{}",
    "lin_-1",
    "lin_nan",
]
JUNK = st.one_of(
    st.sampled_from(JUNK_WORDS),
    st.integers(-(2**70), 2**70).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=6),
)
HP_KEYS = [
    "learning_rate",
    "gamma",
    "gae_lambda",
    "n_steps",
    "batch_size",
    "n_epochs",
    "clip_range",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
    "buffer_size",
    "policy_kwargs",
    "normalize",
    "n_envs",
    "n_timesteps",
    "frame_stack",
    "policy",
    "seed",
    "lr",
    "lambda_",
    "fcnet_hiddens",
    "minibatch_size",
    "",
    "zz",
]
HP_VALUES = st.one_of(
    JUNK,
    st.sampled_from(
        [
            "dict(net_arch=[100000000])",
            "dict(net_arch=[64]*3)",
            "dict(net_arch=[1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1])",
            "dict(activation_fn=nn.Tanh)",
            "dict(a=__import__('os'))",
            "{'norm_obs': True}",
            "lin_3e-4",
            "(1, 'step')",
            "[" * 300 + "]" * 300,
            "[" * 50 + "1" + "]" * 50,
            "MlpPolicy",
            "nn.ReLU",
            "2**100",
        ]
    ),
)
ENV_KEYS = ["density", "field", "start", "goal", "max_episode_steps", "field_mix", "jitter", "scenario", "dt", "zz", ""]
ENV_VALUES = st.one_of(
    JUNK,
    st.sampled_from(
        [
            "'empty'",
            "'forest'",
            "[0,0]",
            "[0,0,0]",
            "[1e308,0]",
            "'suite2d'",
            "'nosuchmix'",
            "0.02",
            "'paper-fig5'",
            "[" * 200 + "]" * 200,
        ]
    ),
)


def mostly(good, junk=JUNK, level: int = 3):
    """A value from ``good``, or ``level`` times in ten junk (low levels: most cases get past the parser)."""
    return st.sampled_from([False] * (10 - level) + [True] * level).flatmap(lambda j: junk if j else good)


def key_value(keys, values):
    return st.tuples(st.sampled_from(keys), values).map(lambda kv: f"{kv[0]}:{kv[1]}")


def _options(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    return [
        a
        for a in parser._actions  # noqa: SLF001
        if a.option_strings and not isinstance(a, (argparse._HelpAction, argparse._VersionAction))
    ]  # noqa: SLF001


def option_argv(data, parser: argparse.ArgumentParser, extra_values: dict, max_options: int = 5) -> list[str]:
    """0..``max_options`` of ``parser``'s options, each with junk values (or one of its choices)."""
    argv: list[str] = []
    for action in data.draw(st.lists(st.sampled_from(_options(parser)), max_size=max_options)):
        flag = data.draw(st.sampled_from(action.option_strings))
        values = extra_values.get(action.dest, JUNK)
        if action.choices:
            values = st.one_of(st.sampled_from(list(action.choices)), values)
        if action.nargs == 0:
            argv.append(flag)
        elif action.nargs in ("*", "+"):
            argv += [flag, *data.draw(st.lists(values, min_size=0 if action.nargs == "*" else 1, max_size=4))]
        else:
            argv += [flag, data.draw(values)]
    return argv


def outcome(fn, argv: list, capsys, events: bool = True) -> str:
    """``fn(argv)`` either returns (``"ok"``) or exits with code 2 and one ``error:`` line (``"error"``)."""
    say = event if events else (lambda *_: None)
    capsys.readouterr()
    try:
        fn(argv)
    except SystemExit as e:
        err = capsys.readouterr().err
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert e.code == 2, (argv, e.code, err)
        assert len(lines) == 1 and ": error: " in lines[0], (argv, err)
        assert "Traceback" not in err, (argv, err)
        say("argparse error" if "--help: the options" in lines[0] else "error past the parser")
        return "error"
    say("passed")
    return "ok"


@pytest.fixture()
def empty_cwd(tmp_path, monkeypatch) -> Path:
    """An empty working folder: validation must leave it empty (nothing is written before training)."""
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    return cwd


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, str]:
    """Configuration files, broken and not, outside the working folder."""
    d = tmp_path_factory.mktemp("files")
    texts = {
        "good.yml": yaml.safe_dump({"RadarAvoid2D-v0": {"n_steps": 32, "batch_size": 32, "n_envs": 2}}),
        "junk.yml": yaml.safe_dump({"RadarAvoid2D-v0": {"gamma": 2, "n_steps": -1}}),
        "broken.yml": "RadarAvoid2D-v0: {n_steps: [\n",
        "tag.yml": "RadarAvoid2D-v0: !!python/object/apply:os.system ['touch pwned']\n",
        "deep.yml": "RadarAvoid2D-v0: " + "[" * 500 + "]" * 500 + "\n",
        "laughs.yml": "".join(
            f"{c}: &{c} [{', '.join([f'*{p}'] * 10) if p else '1, 1, 1, 1, 1, 1, 1, 1, 1, 1'}]\n"
            for p, c in zip(["", "a", "b", "c", "d", "e"], "abcdef")
        ),
        "binary.yml": "\x00\xff\xfe",
        "list.yml": "- 1\n- 2\n",
    }
    out = {}
    for name, text in texts.items():
        (d / name).write_text(text)
        out[name] = str(d / name)
    out["folder"] = str(d)
    out["missing"] = str(d / "missing.yml")
    return out


def conf_paths(files):
    return st.one_of(st.sampled_from([v for k, v in files.items()]), JUNK)


# ----------------------------------------------------------------------------------- train
def train_argv(data, files, out: str) -> list[str]:
    level = data.draw(st.sampled_from([0, 0, 1, 3]), label="junk level")
    given = st.sampled_from([True] * 9 + [False])
    base: list[str] = []
    if data.draw(given):
        base += ["--algo", data.draw(mostly(st.sampled_from(train.ALGOS), level=level))]
    if data.draw(given):
        base += ["--env", data.draw(mostly(st.sampled_from(["RadarAvoid2D-v0", "RadarAvoid3D-v0"]), level=level))]
    if data.draw(given):
        base += ["--out", data.draw(mostly(st.just(out), level=level))]
    values = train_values(files, level)
    deep = []  # the checks past the parser: hyperparameters, env kwargs, the hyperparameter file
    for flag, dest, n in (
        ("--hyperparams", "hyperparams", 3),
        ("--env-kwargs", "env_kwargs", 2),
        ("--conf-file", "conf_file", 1),
    ):
        if data.draw(st.booleans(), label=f"with {flag}"):
            deep += [flag, *data.draw(st.lists(values[dest], min_size=1, max_size=n))]
    return base + option_argv(data, train.build_parser(), values, 3) + deep


def train_values(files, level: int) -> dict:
    """Per option of ``train``: plausible values (in range or just past its edges), ``level`` in ten junk."""
    ints = lambda *v: mostly(st.sampled_from([str(x) for x in v]), level=level)  # noqa: E731
    good_hp = st.sampled_from(
        [
            "gamma:0.99",
            "n_steps:32",
            "batch_size:32",
            "n_epochs:1",
            "learning_rate:lin_3e-4",
            "policy_kwargs:dict(net_arch=[64, 64])",
            "ent_coef:0.0",
            "clip_range:0.2",
            "normalize:False",
            "n_envs:2",
            "frame_stack:2",
            "lr:1e-3",
            "fcnet_hiddens:[8]",
        ]
    )
    good_env = st.sampled_from(
        [
            "field:'empty'",
            "start:[0,0]",
            "goal:[6,0]",
            "max_episode_steps:60",
            "density:0.01",
            "field_mix:'suite2d'",
            "jitter:1.0",
            "scenario:'paper-fig5'",
        ]
    )
    return {
        "timesteps": ints(1, 64, 100, 10**10, 10**10 + 1),
        "n_envs": ints(1, 2, 16, 4096, 4097),
        "eval_freq": ints(1, 64),
        "eval_episodes": ints(1, 2, 10000, 10001),
        "checkpoint_freq": ints(1, 64),
        "seed": ints(0, 1, 2**31 - 1, 2**31),
        "frame_stack": ints(0, 1, 4, 64, 65),
        "verbose": ints(0, 1, 2, 3),
        "num_env_runners": ints(0, 2, 1024, 1025),
        "residual": mostly(st.sampled_from(["turn", "climb", "nope"]), level=level),
        "residual_scale": mostly(st.sampled_from(["0.5", "2", "2.0001", "1e-9"]), level=level),
        "ray": mostly(st.sampled_from(["local", "auto", "nowhere:1"]), level=level),
        "env_kwargs": mostly(good_env, key_value(ENV_KEYS, ENV_VALUES), level=5),
        "hyperparams": mostly(good_hp, key_value(HP_KEYS, HP_VALUES), level=5),
        "conf_file": conf_paths(files),
        "out": mostly(st.just("run"), level=level),
        "algo": st.sampled_from(train.ALGOS),
        "env": st.sampled_from(["RadarAvoid2D-v0", "RadarAvoid3D-v0"]),
        "backend": st.sampled_from(["sb3", "rllib"]),
    }


@pytest.mark.slow
@SETTINGS
@given(data=st.data())
def test_train_parser_and_its_checks(data, files, empty_cwd, capsys):
    argv = train_argv(data, files, str(empty_cwd.parent / "run"))
    result = outcome(train.validate_args, argv, capsys)
    assert not any(empty_cwd.iterdir()) and not (empty_cwd.parent / "run").exists(), argv
    if result == "ok":  # what passed is in range
        a, plan = train.validate_args(argv)
        if plan is not None:
            assert 1 <= plan["n_envs"] <= 4096 and 1 <= plan["timesteps"] <= train.MAX_TIMESTEPS
            assert 0 <= plan["frame_stack"] <= 64 and 1 <= plan["eval_episodes"] <= train.MAX_EVAL_EPISODES
            assert not (a.resume and a.force)


# ----------------------------------------------------------------------------------- sweep
VALID_SWEEP = {
    "name": "s",
    "train": {"algo": "ppo", "env_id": "RadarAvoid2D-v0", "timesteps": 100, "hyperparams": {"n_steps": 32}},
    "search": {"seed": {"grid": [0, 1]}, "hyperparams.learning_rate": {"loguniform": [1e-4, 1e-3]}},
    "heldout": {"suite": "tiny", "episodes": 2},
    "num_samples": 1,
    "cpus_per_trial": 1,
}
SWEEP_JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True),
    st.text(max_size=5),
    st.lists(st.integers(-3, 3), max_size=3),
    st.sampled_from(
        [
            {},
            [],
            {"grid": []},
            {"uniform": [0, float("inf")]},
            {"randint": [1, 10**9]},
            {"grid": list(range(2000))},
            "../x",
            10**30,
            -1,
            0,
        ]
    ),
)


def mutate(data, value):
    """``value`` with one node replaced by junk, removed, or given an unknown key (a copy)."""
    value = json.loads(json.dumps(value))
    if not isinstance(value, (dict, list)) or not value or data.draw(st.integers(0, 4)) == 0:
        return data.draw(SWEEP_JUNK)
    keys = list(value) if isinstance(value, dict) else list(range(len(value)))
    k = data.draw(st.sampled_from(keys))
    op = data.draw(st.sampled_from(["replace", "descend", "descend", "remove", "add"]))
    if op == "remove":
        del value[k]
    elif op == "add" and isinstance(value, dict):
        value[data.draw(st.sampled_from(["bogus", "timesteps", "seed", "n_envs"]))] = data.draw(SWEEP_JUNK)
    elif op == "descend":
        value[k] = mutate(data, value[k])
    else:
        value[k] = data.draw(SWEEP_JUNK)
    return value


@pytest.mark.slow
@SETTINGS
@given(data=st.data())
def test_sweep_parser_and_its_sweep_file(data, files, empty_cwd, tmp_path, capsys):
    spec = tmp_path / "sweep.yml"
    kind = data.draw(st.sampled_from(["mutated", "mutated", "mutated", "file", "junk"]))
    if kind == "mutated":
        spec.write_text(yaml.safe_dump(mutate(data, VALID_SWEEP), allow_unicode=True))
        path = str(spec)
    else:
        path = data.draw(conf_paths(files)) if kind == "file" else data.draw(JUNK)
    argv = [path] + option_argv(data, sweep.build_parser(), {"storage": st.one_of(st.just(str(tmp_path / "st")), JUNK)})
    result = outcome(sweep.validate_args, argv, capsys)
    assert not any(empty_cwd.iterdir()) and not (tmp_path / "st").exists(), argv
    if result == "ok":
        _, s = sweep.validate_args(argv)
        assert 1 <= s.num_samples <= sweep.MAX_SAMPLES and 0 < s.cpus_per_trial <= sweep.MAX_CPUS_PER_TRIAL


def test_sweep_fuzz_control_the_valid_file_passes(tmp_path, capsys):
    spec = tmp_path / "sweep.yml"
    spec.write_text(yaml.safe_dump(VALID_SWEEP))
    assert outcome(sweep.validate_args, [str(spec)], capsys, events=False) == "ok"


# ----------------------------------------------------------------------------------- ablation
@pytest.mark.slow
@settings(SETTINGS, max_examples=40)
@given(data=st.data())
def test_ablation_parser_and_its_plan(data, empty_cwd, capsys):
    labels = st.one_of(st.sampled_from(["forest-dense", "village-3D", "forest", "nope"]), JUNK)
    variants = st.one_of(st.sampled_from(list(ablation.VARIANTS) + ["nope"]), JUNK)
    argv = option_argv(data, ablation.build_parser(), {"fields": labels, "variants": variants, "out": JUNK}, 4)
    result = outcome(ablation.validate_args, argv, capsys)
    assert not any(empty_cwd.iterdir()), argv
    if result == "ok":
        a, cases, runs = ablation.validate_args(argv)
        assert runs and 1 <= a.timesteps <= ablation.MAX_TIMESTEPS and 1 <= a.threads <= ablation.MAX_THREADS


# ----------------------------------------------------------------------------------- radar-avoid
@pytest.mark.slow
@settings(SETTINGS, max_examples=60)
@given(data=st.data())
def test_the_dispatcher_and_every_subcommand_parser(data, files, empty_cwd, capsys):
    top = cli.build_parser()
    subs = top._subparsers._group_actions[0].choices  # noqa: SLF001
    command = data.draw(
        mostly(st.sampled_from(["demo", "figures", "train", "sweep", "ablation", "perf", "bench"]), level=2)
    )
    few = lambda *v: mostly(st.sampled_from([str(x) for x in v]))  # noqa: E731
    demo_figures = {
        "seed": few(0, 1, 2**32 - 1, 2**32),
        "law_2d": few("random", "turn", "safe"),
        "law_3d": few("perpendicular", "climb"),
        "scenario_2d": few("paper-fig5", "", "paper-fig8"),
        "scenario_3d": few("paper-fig8", ""),
        "seeds": few(1, 3, 10000, 10001),
        "workers": few(1, 2, 256, 257),
        "out": few("out"),
        "cache": few("cache", ""),
    }
    if command == "train":
        rest = train_argv(data, files, str(empty_cwd.parent / "run"))
    elif command == "sweep":
        rest = [data.draw(conf_paths(files))] + option_argv(data, sweep.build_parser(), {})
    elif command == "ablation":
        rest = option_argv(data, ablation.build_parser(), {}, 3)
    elif command in ("demo", "figures"):
        rest = option_argv(data, subs[command], demo_figures)
    else:
        rest = data.draw(st.lists(JUNK, max_size=3)) if command not in ("perf", "bench") else []
    argv = [command, *rest] if data.draw(st.integers(0, 19)) else data.draw(st.lists(JUNK, max_size=3))
    outcome(cli.validate_args, argv, capsys)
    assert not any(empty_cwd.iterdir()) and not (empty_cwd.parent / "run").exists(), argv
    assert not os.path.exists(os.path.join(files["folder"], "pwned"))
