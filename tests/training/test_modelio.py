"""Model records and the loaders that unpickle nothing (radar_avoid_gym.training.modelio)."""

from __future__ import annotations

import copy
import io
import json
import math
import shutil
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")
hypothesis = pytest.importorskip("hypothesis")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import radar_avoid_gym  # noqa: E402,F401
from radar_avoid_gym.jsonio import RecordError, parse_json  # noqa: E402
from radar_avoid_gym.training import agents, checkpoints as ckp, modelio, train  # noqa: E402

TINY_2D = {"field": "empty", "start": [0.0, 0.0], "goal": [6.0, 0.0], "max_episode_steps": 60}
ARCH = {
    "ppo": dict(net_arch=[8]),
    "sac": dict(net_arch=[8]),
    "td3": dict(net_arch=[8]),
    "recurrent-ppo": dict(net_arch=[8], lstm_hidden_size=8),
}
SMALL = {
    "ppo": {"n_steps": 16, "batch_size": 16},
    "recurrent-ppo": {"n_steps": 16, "batch_size": 16},
    "sac": {"buffer_size": 1000},
    "td3": {"buffer_size": 1000},
}
FAST = dict(
    progress_bar=False,
    tensorboard=False,
    eval_freq=32,
    eval_episodes=2,
    checkpoint_freq=32,
    n_envs=2,
    env_kwargs=TINY_2D,
    log=lambda *a: None,
)
RUN_HP = {
    "ppo": {"n_steps": 16, "batch_size": 32, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[8])"},
    "sac": {"learning_starts": 16, "buffer_size": 1000, "batch_size": 16, "policy_kwargs": "dict(net_arch=[8])"},
}


def tiny_model(algo: str, seed: int = 0):
    env = gym.make("RadarAvoid2D-v0", **TINY_2D)
    policy = "MlpLstmPolicy" if algo == "recurrent-ppo" else "MlpPolicy"
    return train.algo_class(algo)(policy, env, seed=seed, device="cpu", policy_kwargs=dict(ARCH[algo]), **SMALL[algo])


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> dict:
    """Per algorithm: (zip path, model record) of a tiny untrained model."""
    d = tmp_path_factory.mktemp("models")
    out = {}
    for algo in train.ALGOS:
        m = tiny_model(algo)
        m.num_timesteps, m._n_updates, m._episode_num = 48, 3, 2  # counters the record must carry
        p = d / f"{algo}.zip"
        m.save(p)
        out[algo] = (p, modelio.model_record(m))
    return out


def observations(n: int = 32, seed: int = 0) -> np.ndarray:
    obs = np.random.default_rng(seed).uniform(-1, 1, size=(n, 8)).astype(np.float32)
    obs[:, 0] = np.abs(obs[:, 0])
    return obs


@pytest.mark.parametrize("algo", train.ALGOS)
def test_safe_load_predicts_exactly_as_sb3s_load(saved, algo):
    from stable_baselines3.common.policies import BasePolicy

    zp, rec = saved[algo]
    assert json.loads(json.dumps(rec)) == rec  # plain JSON
    assert rec["algo"] == algo and rec["counters"] == {"num_timesteps": 48, "n_updates": 3, "episode_num": 2}
    pol = modelio.load_model_safely(zp, rec)
    assert isinstance(pol, BasePolicy) and not hasattr(pol, "replay_buffer")  # a policy, no algorithm
    ref = train.algo_class(algo).load(str(zp), device="cpu")
    x = observations()
    starts = np.ones(len(x), dtype=bool)
    a, sa = pol.predict(x, state=None, episode_start=starts, deterministic=True)
    b, sb = ref.predict(x, state=None, episode_start=starts, deterministic=True)
    np.testing.assert_array_equal(a, b)
    if algo == "recurrent-ppo":  # and the LSTM state carries over the same way
        a2, _ = pol.predict(x, state=sa, episode_start=~starts, deterministic=True)
        b2, _ = ref.predict(x, state=sb, episode_start=~starts, deterministic=True)
        np.testing.assert_array_equal(a2, b2)
        assert not np.array_equal(a2, a)


def test_trusted_load_warns_and_allocates_no_replay_buffer(saved):
    zp, _ = saved["sac"]
    with pytest.warns(UserWarning, match="unpickles"):
        m = modelio.load_model_trusted(zp, "sac")
    assert m.replay_buffer.buffer_size == 1  # not the saved 1000 (nor SB3's default 1e6)


def test_a_zip_without_record_is_refused_naming_the_trust_flag(saved):
    zp, _ = saved["ppo"]
    with pytest.raises(RecordError, match="--trust-pickle") as e:
        modelio.load_model(zp, None, "ppo")
    assert "\n" not in str(e.value)


def _set(rec: dict, path: tuple, value) -> dict:
    rec = copy.deepcopy(rec)
    d = rec
    for k in path[:-1]:
        d = d[k]
    if value is _DELETE:
        del d[path[-1]]
    else:
        d[path[-1]] = value
    return rec


_DELETE = object()
_NEST = [8]
for _ in range(80):
    _NEST = [_NEST]

BAD = [
    (("algo",), "a2c", "'algo'"),
    (("algo",), "sac", "the metadata says 'ppo'"),
    (("policy",), "CnnPolicy", "'policy'"),
    (("format",), "radar-avoid-gym/model/9", "'format'"),
    (("extra",), 1, "unknown key"),
    (("counters",), _DELETE, "lacks counters"),
    (("counters", "num_timesteps"), -1, "num_timesteps"),
    (("counters", "num_timesteps"), 10**400, "num_timesteps"),
    (("counters", "n_updates"), 1.5, "n_updates"),
    (("policy_kwargs", "activation_fn"), "os.system", "activation_fn"),
    (("policy_kwargs", "optimizer_class"), "Evil", "optimizer_class"),
    (("policy_kwargs", "optimizer_kwargs"), {"__class__": 1}, "unknown key"),
    (("policy_kwargs", "optimizer_kwargs"), {"eps": "x"}, "eps"),
    (("policy_kwargs", "optimizer_kwargs"), {"eps": 10**400}, "eps"),
    (("policy_kwargs", "optimizer_kwargs"), {"eps": -1.0}, "cannot be built"),
    (("policy_kwargs", "net_arch"), [4096] * 16, "parameters"),
    (("policy_kwargs", "net_arch"), [8] * 17, "layers"),
    (("policy_kwargs", "net_arch"), [0], "net_arch"),
    (("policy_kwargs", "net_arch"), [True], "net_arch"),
    (("policy_kwargs", "net_arch"), _NEST, "net_arch"),
    (("policy_kwargs", "net_arch"), {"pi": [8], "evil": [8]}, "unknown key"),
    (("policy_kwargs", "net_arch"), [16], "does not match"),
    (("policy_kwargs", "log_std_init"), 1e9, "log_std_init"),
    (("policy_kwargs", "log_std_init"), math.nan, "log_std_init"),
    (("policy_kwargs", "ortho_init"), "yes", "ortho_init"),
    (("policy_kwargs", "squash_output"), True, "squash_output"),
    (("policy_kwargs", "features_extractor_class"), "FlattenExtractor", "unknown key"),
    (("policy_kwargs", "use_sde"), _DELETE, "lacks use_sde"),
    (("observation_space", "type"), "Dict", "'type'"),
    (("observation_space", "shape"), [10**9], "shape"),
    (("observation_space", "shape"), [9], "'low' must list 9"),
    (("observation_space", "shape"), [], "shape"),
    (("observation_space", "shape"), [2, 4], "flat"),
    (("observation_space", "dtype"), "object", "dtype"),
    (("observation_space", "low"), [2.0] * 8, "above"),
    (("observation_space", "low"), [math.nan] * 8, "low"),
    (("observation_space", "high"), [1e300] * 8, "high"),
    (("action_space", "high"), [math.inf, math.inf], "finite"),
    (("action_space", "shape"), [3], "'low' must list 3"),
]


@pytest.mark.parametrize("path,value,match", BAD, ids=[f"{'.'.join(p)}={str(v)[:20]}" for p, v, _ in BAD])
def test_bad_model_records_are_one_line_value_errors(saved, path, value, match):
    zp, rec = saved["ppo"]
    with pytest.raises(RecordError, match=match) as e:
        modelio.load_model_safely(zp, _set(rec, path, value), algo="ppo")
    assert "\n" not in str(e.value)


def _rezip(src: Path, dst: Path, replace: dict) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for name in zin.namelist():
            if name in replace:
                if replace[name] is not None:
                    zout.writestr(name, replace[name])
            else:
                zout.writestr(name, zin.read(name))
        for name, data in replace.items():
            if name not in zin.namelist() and data is not None:
                zout.writestr(name, data)
    return dst


class _Marker:
    """Unpickling this creates the file ``path`` (through a builtin: no import of the test module needed)."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_bad_weights_are_refused_and_a_pickle_in_them_is_not_run(saved, tmp_path):
    import pickle

    import torch

    zp, rec = saved["ppo"]
    marker = tmp_path / "ran"
    cases = {
        "missing": ({"policy.pth": None}, "has no policy.pth"),
        "pickle": ({"policy.pth": pickle.dumps(_Marker(marker))}, "does not load as weights"),
        "junk": ({"policy.pth": b"\x00" * 100}, "does not load as weights"),
    }
    sd = modelio.torch_load_weights(zipfile.ZipFile(zp).read("policy.pth"), "policy.pth")
    bad = {k: v.clone() for k, v in sd.items()}
    bad["action_net.weight"][0, 0] = math.nan
    buf = io.BytesIO()
    torch.save(bad, buf)
    cases["nan"] = ({"policy.pth": buf.getvalue()}, "non-finite")
    for name, (replace, match) in cases.items():
        p = _rezip(zp, tmp_path / f"{name}.zip", replace)
        with pytest.raises(RecordError, match=match):
            modelio.load_model_safely(p, rec)
    assert not marker.exists()
    (tmp_path / "not-a-zip.zip").write_bytes(b"hello")
    with pytest.raises(RecordError, match="not a zip"):
        modelio.load_model_safely(tmp_path / "not-a-zip.zip", rec)


# ----------------------------------------------------------------------------------- resume
def _params(zip_path: Path, algo: str) -> dict:
    sd = train.algo_class(algo).load(str(zip_path), device="cpu").policy.state_dict()
    return {k: v.numpy().copy() for k, v in sd.items()}


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_safe_resume_trains_exactly_as_a_resume_through_sb3s_load(tmp_path, monkeypatch, algo):
    kw = dict(FAST, hyperparams=RUN_HP[algo], seed=0)
    a, b = tmp_path / "a", tmp_path / "b"
    train.train(algo, "RadarAvoid2D-v0", out=str(a), timesteps=64, **kw)
    shutil.copytree(a, b)
    m = train.train(algo, "RadarAvoid2D-v0", out=str(a), timesteps=128, resume=True, **kw)
    assert m["resumed_from"] == 64 and m["timesteps"] == 128

    def sb3_load(model, zip_path, record=None, what=None, steps=None):  # what --resume did before
        return type(model).load(str(zip_path), env=model.env, device="cpu", tensorboard_log=model.tensorboard_log)

    monkeypatch.setattr(modelio, "load_state_into", sb3_load)
    train.train(algo, "RadarAvoid2D-v0", out=str(b), timesteps=128, resume=True, **kw)
    pa, pb = _params(a / "model.zip", algo), _params(b / "model.zip", algo)
    assert pa.keys() == pb.keys()
    for k in pa:
        np.testing.assert_array_equal(pa[k], pb[k], err_msg=k)
    assert (
        json.loads((a / "model.json").read_text())["counters"] == json.loads((b / "model.json").read_text())["counters"]
    )


@pytest.mark.slow
def test_resume_refuses_a_record_of_another_model_and_reads_old_records_counters(tmp_path):
    kw = dict(FAST, hyperparams=RUN_HP["ppo"], seed=0)
    out = tmp_path / "run"
    train.train("ppo", "RadarAvoid2D-v0", out=str(out), timesteps=64, **kw)
    assert ckp.candidates(out) == [64, 32]
    rp = ckp.paths(out, 64)["record"]
    rec = json.loads(rp.read_text())
    assert rec["model"]["counters"]["num_timesteps"] == 64
    other = _set(rec, ("model", "policy_kwargs", "net_arch"), [16])
    rp.write_text(json.dumps(other))
    said = []
    m = train.train("ppo", "RadarAvoid2D-v0", out=str(out), timesteps=96, resume=True, **dict(kw, log=said.append))
    assert m["resumed_from"] == 32  # the newest one was skipped, with the reason
    assert any("64 steps" in s and "describes another model (policy_kwargs differ)" in s for s in said), said
    # an older record without a model entry: the counters come from the plain JSON of the zip's data
    old = {k: v for k, v in json.loads(ckp.paths(out, 96)["record"].read_text()).items() if k != "model"}
    ckp.paths(out, 96)["record"].write_text(json.dumps(old))
    m = train.train("ppo", "RadarAvoid2D-v0", out=str(out), timesteps=128, resume=True, **kw)
    assert m["resumed_from"] == 96 and m["timesteps"] == 128


# ----------------------------------------------------------------------------------- shipped agents
def test_shipped_agents_load_safely_and_act_exactly_as_through_sb3s_load():
    from stable_baselines3.common.policies import BasePolicy

    from radar_avoid_gym.training.normstats import load_stats

    names = [n for n in agents.list_agents() if agents.agent_info(n).get("backend") != "rllib"]
    want = {"ppo-mix-2d", "ppo-mix-3d", "ppo-wall-2d", "ppo-shielded-2d", "ppo-shielded-3d", "ppo-moving-2d"}
    want |= {"ppo-nourban-2d", "ppo-novillage-3d", "ppo-fleet-2d", "ppo-fleet-3d", "ppo-swap-2d", "ppo-swap-3d"}
    assert set(names) == want, names  # (the RLlib agents: tests/training/test_rllib_actor.py)
    for n in names:
        meta = agents.agent_info(n)
        pol = agents.load_agent(n)
        assert isinstance(pol.model, BasePolicy), n  # rebuilt from its record, not SB3's load
        d = agents.agents_dir()
        ref_model = train.algo_class(meta["algo"]).load(str(d / f"{n}.zip"), device="cpu")  # our own files
        stats = load_stats(d / f"{n}.vecnormalize.json") if (d / f"{n}.vecnormalize.json").exists() else None
        ref = agents.AgentPolicy(
            ref_model, {**meta, "bins": pol.bins, "shield_params": pol.meta["shield_params"]}, stats
        )
        env = gym.make(meta["env_id"])
        obs, _ = env.reset(seed=7)
        rng = np.random.default_rng(3)
        x = np.stack([obs] + [np.clip(obs + rng.normal(0, 0.1, obs.shape), -1, 1).astype(np.float32) for _ in range(7)])
        for t in range(6):  # a few steps, so that frame stacks fill
            starts = np.full(len(x), t == 0)
            a, _ = pol.predict(x, episode_start=starts)
            b, _ = ref.predict(x, episode_start=starts)
            np.testing.assert_array_equal(a, b, err_msg=n)
            x = np.roll(x, 1, axis=0)


# ----------------------------------------------------------------------------------- fuzz
_JSON_LEAF = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.integers(min_value=10**300, max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["Tanh", "ReLU", "Adam", "MlpPolicy", "Box", "float32", "ppo", "sac", "os.system", "__import__"]),
)
_JSON = st.recursive(
    _JSON_LEAF,
    lambda c: st.one_of(st.lists(c, max_size=5), st.dictionaries(st.text(max_size=8), c, max_size=5)),
    max_leaves=20,
)


def _paths(rec, prefix=()):
    yield prefix
    if isinstance(rec, dict):
        for k, v in rec.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(rec, list) and rec:
        for i in {0, len(rec) - 1}:
            yield from _paths(rec[i], prefix + (i,))


def _deep(depth: int):
    v: object = 1
    for _ in range(depth):
        v = {"a": v}
    return v


def _tweak(draw, value):
    """A value of the same JSON type (often still valid): the mutations that may well load."""
    if isinstance(value, bool):
        return draw(st.booleans())
    if isinstance(value, int):
        return draw(st.one_of(st.integers(-3, 5000), st.integers(min_value=10**15, max_value=10**400)))
    if isinstance(value, float):
        return draw(st.one_of(st.floats(-3.0, 3.0), st.floats(allow_nan=True, allow_infinity=True)))
    if isinstance(value, str):
        return draw(
            st.one_of(
                st.sampled_from(
                    [
                        "Tanh",
                        "ReLU",
                        "ELU",
                        "Adam",
                        "SGD",
                        "MlpPolicy",
                        "MlpLstmPolicy",
                        "float64",
                        "float32",
                        "Box",
                        "ppo",
                        "td3",
                        "os.system",
                    ]
                ),
                st.text(max_size=6),
            )
        )
    if isinstance(value, list):
        return draw(st.lists(st.integers(1, 64), max_size=4)) if all(isinstance(x, int) for x in value) else value
    return value


@st.composite
def mutations(draw, base: dict):
    """A record with 1 to 3 random mutations: same-type tweaks, wrong types, huge ints, NaN, extra or missing keys,
    deep nesting."""
    rec = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(rec) if p]
        path = draw(st.sampled_from(paths))
        kind = draw(st.sampled_from(["tweak"] * 4 + ["replace"] * 2 + ["delete", "add", "deep"]))
        parent = rec
        for k in path[:-1]:
            parent = parent[k]
        key = path[-1]
        if kind == "tweak":
            parent[key] = _tweak(draw, parent[key])
        elif kind == "replace":
            parent[key] = draw(_JSON)
        elif kind == "delete" and isinstance(parent, dict):
            del parent[key]
        elif kind == "add" and isinstance(parent, dict):
            parent[draw(st.text(max_size=8))] = draw(_JSON)
        elif kind == "deep":
            parent[key] = _deep(draw(st.integers(1, 120)))
    return rec


@pytest.fixture(scope="module")
def ppo_saved(saved):
    return saved["ppo"]


@pytest.mark.slow
@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_fuzzed_model_records_load_or_raise_value_error(ppo_saved, data):
    zp, rec = ppo_saved
    bad = data.draw(mutations(rec))
    text = json.dumps(bad)  # what a file holds (NaN/Infinity as Python writes them)
    try:
        value = parse_json(text, "fuzzed record")
        pol = modelio.load_model_safely(zp, value)
    except ValueError:
        return
    act, _ = pol.predict(observations(4), deterministic=True)
    assert act.shape == (4, 2) and np.all(np.isfinite(act))
