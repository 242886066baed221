"""Hostile run folders, agents and records: nothing is unpickled or imported, bad metadata is a one-line ValueError.

Proofs of concept: an entry added to an SB3 zip's ``data`` (cloudpickled, as SB3 writes its
``:serialized:`` values) whose unpickling creates a marker file; SB3's own ``load`` runs it (the
control), and no loader of the project does -- bench ``--run``, ``train --resume`` (with the
checkpoint record's hash updated to match), ``load_run``, ``load_agent_from``, ``load_agent`` and
the agents CLI. The trust flag is what lets SB3's load run, with a warning.
"""

from __future__ import annotations

import base64
import copy
import hashlib
import json
import math
import shutil
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("hypothesis")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import radar_avoid_gym  # noqa: E402,F401
from radar_avoid_gym.jsonio import RecordError  # noqa: E402
from radar_avoid_gym.training import agents, bench, checkpoints as ckp, train  # noqa: E402

TINY_2D = {"field": "empty", "start": [0.0, 0.0], "goal": [6.0, 0.0], "max_episode_steps": 60}
FAST = dict(
    progress_bar=False,
    tensorboard=False,
    eval_freq=32,
    eval_episodes=2,
    checkpoint_freq=32,
    n_envs=2,
    env_kwargs=TINY_2D,
    log=lambda *a: None,
    hyperparams={"n_steps": 16, "batch_size": 32, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[8])"},
)
CASE = next(c for c in bench.suite("tiny") if c.env_id == "RadarAvoid2D-v0")


class Marker:
    """Unpickling an instance creates the file ``path`` (``open`` is a builtin: nothing else to import)."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def inject(zip_path: Path, marker: Path) -> Path:
    """Add a cloudpickled ``data`` entry to an SB3 zip (as SB3 stores its ``:serialized:`` values) that creates ``marker``."""
    import cloudpickle

    with zipfile.ZipFile(zip_path) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    data = json.loads(entries["data"])
    data["innocent_looking"] = {
        ":type:": "<class 'dict'>",
        ":serialized:": base64.b64encode(cloudpickle.dumps(Marker(marker))).decode(),
    }
    entries["data"] = json.dumps(data, indent=4).encode()
    with zipfile.ZipFile(zip_path, "w") as z:
        for n, b in entries.items():
            z.writestr(n, b)
    return zip_path


@pytest.fixture(scope="module")
def base_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("hostile") / "run"
    train.train("ppo", "RadarAvoid2D-v0", out=str(out), timesteps=64, seed=0, **FAST)
    return out


@pytest.fixture
def run(base_run, tmp_path) -> Path:
    d = tmp_path / "run"
    shutil.copytree(base_run, d)
    return d


@pytest.fixture
def marker(tmp_path) -> Path:
    return tmp_path / "the-zip-ran-code"


def test_control_sb3s_own_load_runs_the_injected_code(run, marker):
    from stable_baselines3 import PPO

    inject(run / "model.zip", marker)
    PPO.load(str(run / "model.zip"), device="cpu")
    assert marker.exists()  # so the proofs below would see it


def _predicts(policy) -> None:
    env = gym.make("RadarAvoid2D-v0", **TINY_2D)
    obs, _ = env.reset(seed=0)
    act, _ = policy.predict(obs[None], episode_start=np.array([True]))
    assert act.shape == (1, 2) and np.all(np.isfinite(act))


def test_load_run_unpickles_nothing(run, marker):
    inject(run / "model.zip", marker)
    inject(run / "best_model.zip", marker)
    _predicts(agents.load_run(str(run)))
    _predicts(agents.load_run(str(run), best=True))
    assert not marker.exists()


@pytest.mark.slow
def test_bench_run_unpickles_nothing(run, marker, tmp_path):
    inject(run / "model.zip", marker)
    for kind in ("run", "shielded-run", "memshield-run"):
        _predicts(bench.build_policy(f"{kind}:x", CASE, {"x": str(run)}))
    rc = bench.main(
        [
            "--tiny",
            "--seeds",
            "1",
            "--workers",
            "1",
            "--no-laws",
            "--no-agents",
            "--fields",
            CASE.label,
            "--run",
            f"x={run}",
            "-q",
            "--out",
            str(tmp_path / "bench"),
        ]
    )
    assert rc == 0 and json.loads((tmp_path / "bench" / "bench.json").read_text())["cells_done"] == 3
    assert not marker.exists()


def _rehash(out: Path, steps: int) -> None:
    """What an attacker does after editing a checkpoint zip: update its record's sha256 and size."""
    p = ckp.paths(out, steps)
    rec = json.loads(p["record"].read_text())
    z = p["model"].read_bytes()
    rec["files"]["model"].update(sha256=hashlib.sha256(z).hexdigest(), size=len(z))
    p["record"].write_text(json.dumps(rec))


@pytest.mark.parametrize("with_model_record", [True, False])
def test_train_resume_unpickles_nothing(run, marker, with_model_record):
    newest = ckp.candidates(run)[0]
    inject(ckp.paths(run, newest)["model"], marker)
    _rehash(run, newest)
    if not with_model_record:  # an older checkpoint record: counters from the zip's plain JSON
        p = ckp.paths(run, newest)["record"]
        p.write_text(json.dumps({k: v for k, v in json.loads(p.read_text()).items() if k != "model"}))
    said = []
    m = train.train(
        "ppo", "RadarAvoid2D-v0", out=str(run), timesteps=96, seed=0, resume=True, **dict(FAST, log=said.append)
    )
    assert m["resumed_from"] == newest and m["timesteps"] == 96, said  # it loaded that very checkpoint
    assert not marker.exists()


def test_shipped_agent_loaders_unpickle_nothing(run, marker, tmp_path, monkeypatch):
    store = tmp_path / "store"
    agents.ship(str(run), "tiny", dest=str(store))
    inject(store / "tiny.zip", marker)
    _predicts(agents.load_agent_from(store, "tiny"))
    monkeypatch.setattr(agents, "agents_dir", lambda: store)
    _predicts(agents.load_agent("tiny"))
    for kind in ("agent", "memshield"):
        _predicts(bench.build_policy(f"{kind}:tiny", CASE, {}))
    assert not marker.exists()


def test_agents_cli_unpickles_nothing(run, marker, tmp_path, monkeypatch):
    from radar_avoid_gym.evaluation import evaluate, rows_to_dicts

    def small_heldout_eval(policy, env_id, episodes=16, fields=None):  # one short episode instead of the suite
        rows = rows_to_dicts(evaluate(policy, env_id, TINY_2D, seeds=[agents.HELDOUT_SEED_BASE], num_envs=1))
        return [{"field": "tiny", "episodes": len(rows)}]

    monkeypatch.setattr(agents, "heldout_eval", small_heldout_eval)
    inject(run / "model.zip", marker)
    store = tmp_path / "store"
    assert agents.main([str(run), "tiny", "--dest", str(store), "--episodes", "1"]) == 0
    meta = json.loads((store / "tiny.json").read_text())
    assert meta["eval_heldout"] == [{"field": "tiny", "episodes": 1}] and meta["model"]["algo"] == "ppo"
    assert not marker.exists()


def test_without_a_record_only_the_trust_flag_loads_and_it_warns(run, marker, tmp_path, capsys):
    inject(run / "model.zip", marker)
    (run / "model.json").unlink()  # an older run
    with pytest.raises(RecordError, match="no model record.*--trust-pickle") as e:
        agents.load_run(str(run))
    assert "\n" not in str(e.value)
    with pytest.raises(RecordError, match="--trust-pickle"):
        bench.build_policy("run:x", CASE, {"x": str(run)})
    with pytest.raises(SystemExit) as e:
        agents.main([str(run), "old", "--dest", str(tmp_path / "store"), "--episodes", "0"])
    assert e.value.code == 2 and "--trust-pickle" in capsys.readouterr().err
    assert not marker.exists()
    with pytest.warns(UserWarning, match="unpickles"):
        _predicts(agents.load_run(str(run), trust_pickle=True))
    assert marker.exists()  # the flag is what let SB3's load run it
    marker.unlink()
    with pytest.warns(UserWarning, match="unpickles"):
        bench.build_policy("run:x", CASE, {"x": str(run)}, trust_pickle=True)
    # shipping a trusted old run gives an agent with a record, which then loads safely
    marker.unlink()
    with pytest.warns(UserWarning, match="unpickles"):
        assert (
            agents.main([str(run), "old", "--dest", str(tmp_path / "store"), "--episodes", "0", "--trust-pickle"]) == 0
        )
    marker.unlink()
    _predicts(agents.load_agent_from(tmp_path / "store", "old"))
    assert not marker.exists()


# ----------------------------------------------------------------------------------- RLlib
@pytest.mark.slow
@pytest.mark.ray
def test_rllib_checkpoint_unpickles_nothing(tmp_path, marker):
    pytest.importorskip("ray")
    pytest.importorskip("tree")
    import pickle

    from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from radar_avoid_gym.training import rllib_backend as rb

    env = gym.make("RadarAvoid2D-v0", **TINY_2D)
    module = RLModuleSpec(
        module_class=DefaultPPOTorchRLModule,
        observation_space=env.observation_space,
        action_space=env.action_space,
        inference_only=True,
        model_config={"fcnet_hiddens": [8], "fcnet_activation": "tanh"},
    ).build()
    run = tmp_path / "rl"
    ck = run / rb.FINAL_CHECKPOINT
    module.save_to_path(str(rb.module_path(ck)))  # RLlib's own files (pickles)
    rb.save_module_safely(module, ck)  # what training writes beside them
    (run / "train_meta.json").write_text(
        json.dumps(
            {
                "algo": "ppo",
                "env_id": "RadarAvoid2D-v0",
                "backend": "rllib",
                "env_kwargs": TINY_2D,
                "frame_stack": 0,
                "shield": False,
            }
        )
    )
    ctor = rb.module_path(ck) / "class_and_ctor_args.pkl"
    genuine = ctor.read_bytes()
    ctor.write_bytes(pickle.dumps(Marker(marker)))
    pol = agents.load_run(str(run))
    x = np.random.default_rng(0).uniform(-1, 1, (6, 8)).astype(np.float32)
    np.testing.assert_array_equal(pol.predict(x)[0], rb.RLlibPolicy(module).predict(x)[0])
    _predicts(bench.build_policy("memshield-run:x", CASE, {"x": str(run)}))
    assert not marker.exists()
    (ck / rb.MODULE_RECORD).unlink()  # an older run
    with pytest.raises(RecordError, match="--trust-pickle"):
        agents.load_run(str(run))
    assert not marker.exists()
    ctor.write_bytes(genuine)
    with pytest.warns(UserWarning, match="unpickles"):
        pol = agents.load_run(str(run), trust_pickle=True)
    np.testing.assert_array_equal(pol.predict(x)[0], rb.RLlibPolicy(module).predict(x)[0])


@pytest.mark.ray
def test_bad_rllib_module_records_are_value_errors(tmp_path):
    pytest.importorskip("ray")
    pytest.importorskip("tree")
    from radar_avoid_gym.training import rllib_backend as rb

    good = {
        "format": rb.MODULE_FORMAT,
        "module_class": "DefaultPPOTorchRLModule",
        "observation_space": {"type": "Box", "shape": [8], "dtype": "float32", "low": [-1.0] * 8, "high": [1.0] * 8},
        "action_space": {"type": "Box", "shape": [2], "dtype": "float32", "low": [-1.0] * 2, "high": [1.0] * 2},
        "inference_only": True,
        "model_config": {"fcnet_hiddens": [8], "fcnet_activation": "tanh"},
    }
    rb.validate_module_record(good, "rec")
    for path, value, match in (
        (("module_class",), "os.system", "module_class"),
        (("model_config", "fcnet_activation"), "__import__", "fcnet_activation"),
        (("model_config", "fcnet_hiddens"), [4096] * 16, "parameters"),
        (("model_config", "fcnet_kernel_initializer"), "os.system", "unknown key"),
        (("model_config", "log_std_clip_param"), 10**400, "log_std_clip_param"),
        (("inference_only",), "yes", "inference_only"),
    ):
        bad = copy.deepcopy(good)
        d = bad
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
        with pytest.raises(RecordError, match=match):
            rb.validate_module_record(bad, "rec")
    (tmp_path / rb.MODULE_RECORD).write_text(json.dumps(good))
    with pytest.raises(RecordError, match="missing"):
        rb.load_module_safely(tmp_path)
    (tmp_path / rb.MODULE_STATE).write_bytes(b"not torch")
    with pytest.raises(RecordError, match="does not load as weights"):
        rb.load_module_safely(tmp_path)


# ----------------------------------------------------------------------------------- item 2: env ids
@pytest.fixture
def evil_module(tmp_path, monkeypatch) -> tuple[str, Path]:
    """A module on sys.path whose import creates a marker file."""
    name = "radar_avoid_evil_mod"
    marker = tmp_path / "imported"
    (tmp_path / "mods").mkdir()
    (tmp_path / "mods" / f"{name}.py").write_text(f"open({str(marker)!r}, 'w').close()\n")
    monkeypatch.syspath_prepend(str(tmp_path / "mods"))
    sys.modules.pop(name, None)
    yield name, marker
    sys.modules.pop(name, None)


def test_control_gym_make_imports_the_module_of_a_foreign_id(evil_module):
    name, marker = evil_module
    with pytest.raises(gym.error.NameNotFound):  # after importing the module
        gym.make(f"{name}:Foo2D-v0")
    assert marker.exists()  # what a foreign env id in a record would do


def _edit(path: Path, **changes) -> None:
    meta = json.loads(path.read_text())
    for k, v in changes.items():
        if v is _DEL:
            meta.pop(k, None)
        else:
            meta[k] = v
    path.write_text(json.dumps(meta))


_DEL = object()


@pytest.mark.parametrize("foreign", ["this:Foo2D-v0", "radar_avoid_evil_mod:Foo2D-v0"])
def test_a_foreign_env_id_is_refused_and_never_imported(run, tmp_path, evil_module, foreign):
    name, marker = evil_module
    assert "this" not in sys.modules
    residual = {"law": "turn", "scale": 0.5}  # the entry that made the loader call gym.make
    _edit(run / "train_meta.json", env_id=foreign, residual=residual)
    with pytest.raises(ValueError, match=r"train_meta.json: 'env_id' must be one of RadarAvoid2D-v0, RadarAvoid3D-v0"):
        agents.load_run(str(run))
    with pytest.raises(ValueError, match="'env_id'"):
        bench.build_policy("run:x", CASE, {"x": str(run)})
    store = tmp_path / "store"
    shutil.copytree(run, tmp_path / "clean")
    _edit(tmp_path / "clean" / "train_meta.json", env_id="RadarAvoid2D-v0", residual=None)
    agents.ship(str(tmp_path / "clean"), "a", dest=str(store))
    _edit(store / "a.json", env_id=foreign, residual=residual)
    with pytest.raises(ValueError, match=r"a.json: 'env_id'"):
        agents.load_agent_from(store, "a")
    assert not marker.exists() and name not in sys.modules and "this" not in sys.modules


# ----------------------------------------------------------------------------------- item 3: metadata fields
BAD_META = [
    ("frame_stack", 1e11, "frame_stack"),
    ("frame_stack", 10**11, "frame_stack"),
    ("frame_stack", -3, "frame_stack"),
    ("frame_stack", 65, "frame_stack"),
    ("frame_stack", "4", "frame_stack"),
    ("frame_stack", 4, "observes shape"),
    ("bins", 1e9, "bins"),
    ("bins", 10**9, "bins"),
    ("bins", 0, "bins"),
    ("bins", 4, "radar bins"),
    ("dim", 7, "dim"),
    ("dim", 3, "'dim' is 3, but env_id RadarAvoid2D-v0 is 2D"),
    ("dim", "2", "dim"),
    ("shield_params", {"bogus": 1.0}, "unknown key.*bogus"),
    ("shield_params", {"capacity": 10**9}, "capacity"),
    ("shield_params", {"radar_range": "far"}, "radar_range"),
    ("shield_params", {"radar_range": -1.0}, "radar_range"),
    ("shield_params", {"braking": 1}, "braking"),
    ("shield_params", [1], "shield_params"),
    ("residual", {"law": "nope"}, "residual.*unknown"),
    ("residual", {"law": ["turn"]}, "residual"),
    ("residual", {"law": "turn", "scale": 10**400}, "scale"),
    ("residual", {"law": "turn", "scale": math.nan}, "scale"),
    ("residual", {"law": "climb"}, "residual.*3D"),
    ("residual", {"law": "turn", "x": 1}, "residual"),
    ("residual", "turn", "residual"),
    ("env_kwargs", [1], "env_kwargs"),
    ("env_kwargs", {"density": 1e9}, "env_kwargs.*density"),
    ("env_kwargs", {"bogus": 1}, "env_kwargs.*bogus"),
    ("env_kwargs", {"field_mix": 5}, "field_mix"),
    ("env_id", "RadarAvoid4D-v0", "env_id"),
    ("env_id", _DEL, "no 'env_id'"),
    ("env_id", 2, "env_id"),
    ("algo", "a2c", "algo"),
    ("algo", "sac", "'algo' is 'ppo', but the metadata says 'sac'"),
    ("backend", "tensorflow", "backend"),
    ("shield", "yes", "shield"),
    ("normalize", 1, "normalize"),
    ("seed", -1, "seed"),
    ("seed", 2**40, "seed"),
    ("name", 5, "name"),
    ("timesteps", -5, "timesteps"),
    ("n_envs", 10**6, "n_envs"),
    ("model", [], "model"),
]


@pytest.mark.parametrize("field,value,match", BAD_META, ids=[f"{f}={str(v)[:16]}" for f, v, _ in BAD_META])
def test_bad_run_metadata_is_a_one_line_value_error(run, field, value, match):
    _edit(run / "train_meta.json", **{field: value})
    with pytest.raises(ValueError, match=match) as e:
        agents.load_run(str(run))
    msg = str(e.value)
    assert "\n" not in msg and ("train_meta.json" in msg or (field == "algo" and "model.json" in msg)), msg


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("frame_stack", 1e11, "frame_stack"),
        ("bins", 10**9, "bins"),
        ("shield_params", {"bogus": 1.0}, "bogus"),
        ("dim", 7, "dim"),
        ("model", "x", "model"),
    ],
)
def test_bad_agent_metadata_is_a_one_line_value_error(run, tmp_path, field, value, match):
    store = tmp_path / "store"
    agents.ship(str(run), "a", dest=str(store))
    _edit(store / "a.json", **{field: value})
    with pytest.raises(ValueError, match=match) as e:
        agents.load_agent_from(store, "a")
    assert "\n" not in str(e.value) and "a.json" in str(e.value)


def test_unreadable_metadata_files_are_value_errors(run):
    p = run / "train_meta.json"
    for text in (
        "{",
        "[1, 2]",
        "[" * 100 + "]" * 100,
        '{"env_id": "RadarAvoid2D-v0", "algo": "ppo", "frame_stack": NaN}',
    ):
        p.write_text(text)
        with pytest.raises(ValueError, match="train_meta.json"):
            agents.load_run(str(run))


# ----------------------------------------------------------------------------------- fuzz
_LEAF = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 100),
    st.integers(min_value=2**31, max_value=10**400),
    st.integers(max_value=-(2**31)),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=10),
    st.sampled_from(
        [
            "RadarAvoid2D-v0",
            "RadarAvoid3D-v0",
            "this:Foo2D-v0",
            "ppo",
            "sac",
            "turn",
            "safe",
            "climb",
            "native",
            "rllib",
            "empty",
            "forest",
        ]
    ),
)
_ANY = st.recursive(
    _LEAF,
    lambda c: st.one_of(st.lists(c, max_size=4), st.dictionaries(st.text(max_size=8), c, max_size=4)),
    max_leaves=12,
)
_FIELDS = [
    "env_id",
    "algo",
    "backend",
    "frame_stack",
    "bins",
    "dim",
    "shield",
    "normalize",
    "seed",
    "name",
    "timesteps",
    "n_envs",
    "env_kwargs",
    "shield_params",
    "residual",
    "model",
    "other",
]


def _nest(depth: int):
    v: object = 0
    for _ in range(depth):
        v = [v]
    return v


@st.composite
def meta_mutations(draw, base: dict):
    meta = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        field = draw(st.sampled_from(_FIELDS))
        kind = draw(st.sampled_from(["value", "value", "delete", "deep", "sub"]))
        if kind == "value":
            meta[field] = draw(_ANY)
        elif kind == "delete":
            meta.pop(field, None)
        elif kind == "deep":
            meta[field] = _nest(draw(st.integers(1, 120)))
        else:  # a key inside an object field (env_kwargs, shield_params, residual, model)
            sub = draw(st.sampled_from(["env_kwargs", "shield_params", "residual"]))
            entry = meta.get(sub) if isinstance(meta.get(sub), dict) else {}
            key = draw(
                st.sampled_from(
                    [
                        "radar_range",
                        "capacity",
                        "braking",
                        "law",
                        "scale",
                        "density",
                        "field",
                        "radar_bins",
                        "jitter",
                        "x",
                    ]
                )
            )
            entry[key] = draw(_LEAF)
            meta[sub] = entry
    return meta


@pytest.fixture(scope="module")
def fuzz_run(base_run, tmp_path_factory) -> tuple[Path, dict]:
    d = tmp_path_factory.mktemp("fuzz") / "run"
    shutil.copytree(base_run, d)
    meta = json.loads((d / "train_meta.json").read_text())
    from radar_avoid_gym.training.shield import ShieldParams

    meta.update(dim=2, bins=1, shield_params=ShieldParams().as_dict(), residual=None, name="fuzz")
    return d, meta


@pytest.mark.slow
@settings(
    max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_fuzzed_metadata_loads_or_raises_value_error(fuzz_run, data):
    d, base = fuzz_run
    meta = data.draw(meta_mutations(base))
    (d / "train_meta.json").write_text(json.dumps(meta))
    try:
        pol = agents.load_run(str(d))
    except ValueError:
        return
    _predicts(pol)
