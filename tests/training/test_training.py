"""Tiny-budget tests of radar_avoid_gym.training: every algorithm, save/load, resume, curriculum, shield, bench."""

from __future__ import annotations

import inspect
import json

import gymnasium as gym
import numpy as np
import pytest

yaml = pytest.importorskip("yaml")

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

import radar_avoid_gym  # noqa: E402,F401
from radar_avoid_gym.training import agents, bench, train  # noqa: E402
from radar_avoid_gym.training.hyperparams_parser import parse_hyperparams  # noqa: E402
from radar_avoid_gym.training.curriculum import Curriculum, CurriculumCallback  # noqa: E402
from radar_avoid_gym.training.envs import get_field_options, make_vec, native_vector_env  # noqa: E402
from radar_avoid_gym.training.shield import ShieldParams, ShieldWrapper, layout_for, shield_actions  # noqa: E402

TINY_2D = {"field": "empty", "start": [0.0, 0.0], "goal": [6.0, 0.0], "max_episode_steps": 60}
FAST = dict(progress_bar=False, tensorboard=True, eval_freq=64, eval_episodes=2, checkpoint_freq=64, n_envs=2)
SMALL = {
    "ppo": {"n_steps": 32, "batch_size": 32, "n_epochs": 1},
    "recurrent-ppo": {"n_steps": 32, "batch_size": 32, "n_epochs": 1},
    "sac": {"learning_starts": 32, "buffer_size": 1000, "batch_size": 32},
    "td3": {"learning_starts": 32, "buffer_size": 1000, "batch_size": 32},
}


@pytest.mark.slow
@pytest.mark.parametrize("algo", train.ALGOS)
def test_tiny_training_each_algo(tmp_path, algo):
    meta = train.train(
        algo,
        "RadarAvoid2D-v0",
        out=str(tmp_path),
        timesteps=128,
        seed=1,
        env_kwargs=TINY_2D,
        hyperparams=SMALL[algo],
        **FAST,
    )
    assert meta["timesteps"] >= 128 and meta["backend"] == "native"
    for f in ("model.zip", "vecnormalize.json", "train_meta.json", "eval/evaluations.npz"):
        assert (tmp_path / f).exists(), f
    assert list((tmp_path / "checkpoints").glob("rl_model_*_steps.zip"))
    assert list((tmp_path / "tb").iterdir())
    z = np.load(tmp_path / "eval" / "evaluations.npz")
    assert "successes" in z.files  # EvalCallback logged is_success
    policy = agents.load_run(str(tmp_path))
    env = gym.make("RadarAvoid2D-v0", **TINY_2D)
    obs, _ = env.reset(seed=5)
    act, state = policy.predict(obs, episode_start=np.array([True]))
    assert act.shape == (2,) and np.all(np.abs(act) <= 1.0)


@pytest.mark.slow
def test_save_load_round_trip(tmp_path):
    run = tmp_path / "run"
    train.train(
        "ppo",
        "RadarAvoid2D-v0",
        out=str(run),
        timesteps=64,
        seed=0,
        env_kwargs=TINY_2D,
        hyperparams=SMALL["ppo"],
        **FAST,
    )
    store = tmp_path / "store"
    agents.ship(str(run), "tiny-ppo", dest=str(store), extra={"note": "test"})
    meta = json.loads((store / "tiny-ppo.json").read_text())
    assert meta["name"] == "tiny-ppo" and meta["seed"] == 0 and meta["note"] == "test" and "command" in meta
    assert not list(store.glob("*.pkl")) and (store / "tiny-ppo.vecnormalize.json").exists()
    loaded = agents.load_agent_from(store, "tiny-ppo")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from radar_avoid_gym.training.envs import make_vec
    from radar_avoid_gym.training.normstats import load_stats

    model = PPO.load(str(run / "model.zip"), device="cpu")
    vn = load_stats(run / "vecnormalize.json").apply_to(VecNormalize(make_vec("RadarAvoid2D-v0", 1, 0, TINY_2D)[0]))
    obs = np.random.default_rng(0).uniform(-1, 1, size=(5, 8)).astype(np.float32)
    obs[:, 0] = np.abs(obs[:, 0])
    ref, _ = model.predict(vn.normalize_obs(obs), deterministic=True)
    got, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_allclose(got, np.clip(ref, -1, 1), atol=1e-6)


@pytest.mark.slow
def test_resume_continues_step_count(tmp_path):
    kw = dict(env_kwargs=TINY_2D, hyperparams=SMALL["ppo"], **FAST)
    m1 = train.train("ppo", "RadarAvoid2D-v0", out=str(tmp_path), timesteps=64, seed=0, **kw)
    assert m1["timesteps"] == 64 and m1["resumed_from"] is None
    m2 = train.train("ppo", "RadarAvoid2D-v0", out=str(tmp_path), timesteps=192, seed=0, resume=True, **kw)
    assert m2["resumed_from"] == 64
    assert m2["timesteps"] == 192
    assert m2["train_wall_s_total"] > m2["train_wall_s"]


@pytest.mark.slow
def test_cli_main(tmp_path):
    rc = train.main(
        [
            "--algo",
            "ppo",
            "--env",
            "RadarAvoid2D-v0",
            "--env-kwargs",
            "field:'empty'",
            "start:[0,0]",
            "goal:[6,0]",
            "max_episode_steps:60",
            "--timesteps",
            "64",
            "--n-envs",
            "2",
            "--out",
            str(tmp_path),
            "--no-progress",
            "--eval-freq",
            "64",
            "--eval-episodes",
            "2",
            "--checkpoint-freq",
            "64",
            "--hyperparams",
            "n_steps:32",
            "batch_size:32",
            "-v",
            "0",
        ]
    )
    assert rc == 0
    meta = json.loads((tmp_path / "train_meta.json").read_text())
    assert meta["command"].startswith("radar-avoid train --algo ppo")
    assert meta["env_kwargs"]["field"] == "empty"


def test_curriculum_steps_up():
    cur = Curriculum([{"density": 0.003}, {"density": 0.01}, {"density": 0.03}], threshold=0.5)
    assert not cur.update(0.4) and cur.stage == 0
    assert cur.update(0.5) and cur.stage == 1
    assert cur.update(1.0) and cur.stage == 2 and cur.done
    assert not cur.update(1.0) and cur.stage == 2

    # the callback moves the envs' field options (native vector env) when the eval success rate is high
    venv, backend = make_vec("RadarAvoid2D-v0", 2, 0, {}, curriculum=True)
    eval_env, _ = make_vec("RadarAvoid2D-v0", 1, 99, {}, curriculum=True)
    assert backend == "native" and native_vector_env(venv) is not None
    cur = Curriculum([{"density": 0.002}, {"density": 0.05}], threshold=0.5)
    cb = CurriculumCallback(cur, venv, eval_env)
    assert get_field_options(venv)["density"] == 0.002

    class FakeEval:
        _is_success_buffer = [True, True, False]

    from stable_baselines3.common.logger import configure

    cb.parent = FakeEval()
    cb.model = type("FakeModel", (), {"logger": configure(None, [""]), "num_timesteps": 100})()
    cb.num_timesteps = 100
    venv.reset()
    n_before = len(native_vector_env(venv).sub_env(0).world.shapes)
    cb.on_step()
    assert cur.stage == 1 and cb.history[-1]["advanced"]
    assert get_field_options(venv)["density"] == 0.05
    assert get_field_options(eval_env)["density"] == 0.05
    venv.reset()  # the next episodes draw their fields with the new options
    n_after = len(native_vector_env(venv).sub_env(0).world.shapes)
    assert n_after > n_before
    # the DummyVecEnv fallback takes the same options through its wrapper
    dv, backend = make_vec("RadarAvoid2D-v0", 1, 0, {}, curriculum=True, native=False)
    assert backend == "dummy"
    CurriculumCallback(Curriculum([{"density": 0.03}]), dv, dv)
    assert get_field_options(dv)["density"] == 0.03


def test_native_vector_env_set_field_options():
    vec = gym.make_vec("RadarAvoid2D-v0", num_envs=2, vectorization_mode="vector_entry_point", density=0.002)
    vec.reset(seed=0)
    before = len(vec.unwrapped.sub_env(0).world.shapes)
    vec.unwrapped.set_field_options(density=0.06)
    assert vec.unwrapped.field_source.options["density"] == 0.06
    assert len(vec.unwrapped.sub_env(0).world.shapes) == before  # the running episode keeps its field
    vec.reset(seed=0)
    assert len(vec.unwrapped.sub_env(0).world.shapes) > before
    with pytest.raises(ValueError):
        vec.unwrapped.set_field_options(no_such_option=1)


@pytest.mark.slow
def test_curriculum_resume_restores_stage(tmp_path):
    kw = dict(hyperparams=SMALL["ppo"], **FAST)
    kwargs = {"start": [0.0, 0.0], "goal": [8.0, 0.0], "max_episode_steps": 60}
    train.train(
        "ppo", "RadarAvoid2D-v0", out=str(tmp_path), timesteps=64, seed=0, env_kwargs=kwargs, curriculum=True, **kw
    )
    assert json.loads((tmp_path / "curriculum.json").read_text())["stage"] == 0
    rec_path = tmp_path / "checkpoints" / "rl_model_64_steps.json"  # the stage is resumed from the checkpoint's record
    rec = json.loads(rec_path.read_text())
    rec["curriculum"]["stage"] = 2
    rec_path.write_text(json.dumps(rec))
    m = train.train(
        "ppo",
        "RadarAvoid2D-v0",
        out=str(tmp_path),
        timesteps=128,
        seed=0,
        env_kwargs=kwargs,
        curriculum=True,
        resume=True,
        **kw,
    )
    assert m["curriculum"]["stage"] >= 2


@pytest.mark.slow
def test_frame_stack_training(tmp_path):
    meta = train.train(
        "ppo",
        "RadarAvoid2D-v0",
        out=str(tmp_path),
        timesteps=64,
        seed=0,
        env_kwargs=TINY_2D,
        frame_stack=3,
        hyperparams=SMALL["ppo"],
        **FAST,
    )
    assert meta["frame_stack"] == 3
    pol = agents.load_run(str(tmp_path))
    obs = np.zeros((2, 8), dtype=np.float32)
    a, _ = pol.predict(obs, episode_start=np.array([True, True]))
    assert a.shape == (2, 2)
    assert pol._stack.shape == (2, 24)
    # batched predict: a row flagged episode_start restarts its stack, the others keep theirs
    o1 = np.full((2, 8), 0.5, dtype=np.float32)
    pol.predict(o1, episode_start=np.array([False, False]))
    pol.predict(o1, episode_start=np.array([True, False]))
    np.testing.assert_allclose(pol._stack[0], np.r_[np.zeros(16), o1[0]])
    np.testing.assert_allclose(pol._stack[1], np.r_[np.zeros(8), o1[1], o1[1]])
    # and the harness's batched run of it matches one env at a time (episode_start per wave)
    from radar_avoid_gym.evaluation import evaluate

    kw = dict(TINY_2D, max_episode_steps=30)
    one = [(r.success, r.steps) for r in evaluate(pol, "RadarAvoid2D-v0", kw, seeds=[7, 8], num_envs=1)]
    two = [(r.success, r.steps) for r in evaluate(pol, "RadarAvoid2D-v0", kw, seeds=[7, 8], num_envs=2)]
    assert one == two


def test_shield_eqs_6_to_8():
    p = ShieldParams()
    lay = layout_for(2, 1, p)
    obs = np.zeros((3, lay.size), dtype=np.float32)
    s = lay.slices
    obs[:, s["radar_axis"]] = [1.0, 0.0]
    obs[:, s["velocity"]] = [1.0, 0.0]  # 3 m/s along +x -> r_cr = 1.5 m
    obs[0, s["ranges"]] = 1.0  # nothing in range: unchanged
    obs[1, s["ranges"]] = 2.0 / 15.0  # 2 m < r_cr + r_avoid = 2.5 m: k = 1, component removed
    obs[2, s["ranges"]] = 5.0 / 15.0  # k = exp(-5 + 2.5)
    act = np.array([[1.0, 0.2], [1.0, 0.2], [1.0, 0.2]], dtype=np.float32)
    out = shield_actions(obs, act, lay, p)
    n = np.linalg.norm(act[0])
    np.testing.assert_allclose(out[0], act[0] / max(1, n), atol=1e-6)
    np.testing.assert_allclose(out[1], [0.0, 0.2 / n], atol=1e-6)
    k = np.exp(-5 + 2.5)
    np.testing.assert_allclose(out[2], [(1 - k) / n, 0.2 / n], atol=1e-6)
    # moving away from the obstacle is never modified
    back = shield_actions(obs[1:2], np.array([[-1.0, 0.0]]), lay, p)
    np.testing.assert_allclose(back, [[-1.0, 0.0]], atol=1e-6)
    # the wrapper runs
    env = ShieldWrapper(gym.make("RadarAvoid2D-v0"))
    env.reset(seed=0)
    for _ in range(5):
        env.step(env.action_space.sample())


def test_hyperparams_are_rl_zoo3_format():
    """Each YAML is keyed by env id with rl-zoo3's keys plus constructor arguments of the algorithm."""
    zoo_keys = set(train.ZOO_KEYS)
    for algo in train.ALGOS:
        cls = train.algo_class(algo)
        ctor = set(inspect.signature(cls.__init__).parameters)
        data = yaml.safe_load(train.hyperparams_path(algo).read_text())
        for env_id in radar_avoid_gym.ENV_IDS:
            entry = data[env_id]
            assert "policy" in entry and "n_timesteps" in entry
            for k in entry:
                assert k in zoo_keys or k in ctor, (algo, env_id, k)
            parsed = parse_hyperparams(entry)
            assert isinstance(parsed.get("policy_kwargs", {}), dict)
    assert train.hyperparams_path("recurrent-ppo").name == "ppo_lstm.yml"  # rl-zoo3's name for RecurrentPPO


@pytest.mark.slow
def test_rl_zoo3_trains_the_env(tmp_path):
    """rl-zoo3 (optional: ``pip install rl_zoo3==2.9.2``) trains the env with the project's YAML."""
    pytest.importorskip("rl_zoo3")
    import os
    import subprocess
    import sys

    cmd = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        "ppo",
        "--env",
        "RadarAvoid2D-v0",
        "--gym-packages",
        "radar_avoid_gym",
        "--conf-file",
        str(train.hyperparams_path("ppo")),
        "-n",
        "256",
        "-f",
        str(tmp_path),
        "--seed",
        "0",
        "--env-kwargs",
        "field:'empty'",
        "start:[0,0]",
        "goal:[6,0]",
        "max_episode_steps:60",
        "--hyperparams",
        "n_envs:2",
        "n_steps:64",
        "batch_size:64",
    ]
    subprocess.run(cmd, check=True, timeout=120, env=dict(os.environ, OMP_NUM_THREADS="1"), capture_output=True)
    assert list(tmp_path.glob("ppo/RadarAvoid2D-v0_*/RadarAvoid2D-v0.zip"))


def test_bench_tiny_suite_writes_files(tmp_path):
    res = bench.bench(
        str(tmp_path), "tiny", seeds=1, workers=1, include_agents=False, only=["nominal", "turn"], verbose=False
    )
    for f in ("bench.md", "bench.csv", "episodes.csv", "bench.json", "success_vs_density.svg"):
        assert (tmp_path / f).exists(), f
    rows = res["summary"]
    assert {r["policy"] for r in rows} >= {"law:nominal", "law:turn"}
    for r in rows:
        assert 0.0 <= r["success_lo"] <= r["success"] <= r["success_hi"] <= 1.0
    md = (tmp_path / "bench.md").read_text()
    assert "Wilson" in md and "law:nominal" in md


def test_bench_with_run_and_shield(tmp_path):
    run = tmp_path / "run"
    train.train(
        "ppo",
        "RadarAvoid2D-v0",
        out=str(run),
        timesteps=64,
        seed=0,
        env_kwargs=TINY_2D,
        hyperparams=SMALL["ppo"],
        **FAST,
    )
    rc = bench.main(
        [
            "--tiny",
            "--seeds",
            "1",
            "--workers",
            "1",
            "--no-agents",
            "--only",
            "run",
            "--run",
            f"r={run}",
            "--out",
            str(tmp_path / "b"),
            "-q",
        ]
    )
    assert rc == 0
    text = (tmp_path / "b" / "bench.csv").read_text()
    assert "run:r" in text and "shielded-run:r" in text


def test_wilson():
    from radar_avoid_gym.training.bench import wilson

    lo, hi = wilson(8, 10)
    assert 0.49 < lo < 0.5 and 0.94 < hi < 0.95
    assert wilson(0, 5)[0] == 0.0


def test_shipped_agents_load():
    names = agents.list_agents()
    if not names:
        pytest.skip("no shipped agents yet")
    for n in names:
        meta = agents.agent_info(n)
        assert (agents.agents_dir() / f"{n}.zip").stat().st_size < 2_000_000
        for k in ("command", "seed", "timesteps", "train_wall_s", "env_id"):
            assert k in meta, (n, k)
        pol = agents.load_agent(n)
        env = gym.make(meta["env_id"])
        obs, _ = env.reset(seed=3)
        a, _ = pol.predict(obs, episode_start=np.array([True]))
        assert a.shape == env.action_space.shape


def test_shipped_agents_hold_what_reproduces_them():
    """Each shipped agent's JSON: its command parses to the recorded settings, and it has a held-out evaluation."""
    import shlex

    names = agents.list_agents()
    if not names:
        pytest.skip("no shipped agents yet")
    parser = train.build_parser()
    for n in names:
        meta = agents.agent_info(n)
        argv = shlex.split(meta["command"])
        assert argv[:2] == ["radar-avoid", "train"], n
        a = parser.parse_args(argv[2:])
        assert (a.algo, a.env, a.seed) == (meta["algo"], meta["env_id"], meta["seed"]), n
        assert a.timesteps <= meta["timesteps"] < a.timesteps + 8192, n  # whole rollouts past the budget
        assert bool(a.shield) == bool(meta["shield"]) and int(a.frame_stack) == int(meta["frame_stack"] or 0), n
        assert a.vehicles == int(meta.get("vehicles") or 1), n
        if a.env_kwargs is not None:
            kw = train.parse_env_kwargs(a.env_kwargs)
            if a.vehicles > 1:  # a shared policy of the multi-vehicle env: its own kwargs are recorded apart
                multi = dict(meta["multi"])
                assert multi.pop("num_vehicles") == a.vehicles, n
                assert kw == {**meta["env_kwargs"], **multi}, n
            else:
                assert kw == meta["env_kwargs"], n
        assert (a.residual or None) == ((meta.get("residual") or {}).get("law")), n
        if a.residual:
            assert a.residual_scale == meta["residual"]["scale"], n
        assert meta["train_wall_s"] > 0 and meta["dim"] in (2, 3) and meta["model_file"] == f"{n}.zip", n
        cells = meta.get("eval_heldout") or []
        assert cells, n
        for c in cells:
            assert 0.0 <= c["success_lo"] <= c["success"] <= c["success_hi"] <= 1.0, (n, c)
            assert c["field"] in {case.label for case in bench.suite("default")}, (n, c)


def test_bench_reads_every_shipped_agent():
    names = agents.list_agents()
    if not names:
        pytest.skip("no shipped agents yet")
    listed = bench.policy_names(2, {}, include_laws=False) + bench.policy_names(3, {}, include_laws=False)
    for n in names:
        assert f"agent:{n}" in listed and f"memshield:{n}" in listed, n
        meta = agents.agent_info(n)
        case = next(c for c in bench.suite("default") if c.env_id == meta["env_id"])
        for kind in ("agent", "memshield"):
            pol = bench.build_policy(f"{kind}:{n}", case, {})
            env = gym.make(case.env_id, **case.kwargs)
            obs, _ = env.reset(seed=1)
            a, _ = pol.predict(obs[None], episode_start=np.array([True]))
            assert a.shape == (1,) + env.action_space.shape and np.all(np.isfinite(a)), (kind, n)


@pytest.mark.slow
def test_a_given_density_turns_the_default_curriculum_off(tmp_path):
    """--env-kwargs density:0.08 trains at 0.08 (the curriculum would set its own densities); asking for both is an error."""
    common = dict(
        timesteps=64,
        seed=0,
        n_envs=2,
        hyperparams={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
        progress_bar=False,
        tensorboard=False,
        eval_freq=64,
        eval_episodes=2,
    )
    meta = train.train("ppo", "RadarAvoid2D-v0", out=str(tmp_path / "a"), env_kwargs={"density": 0.08}, **common)
    assert meta["curriculum"] is None and meta["env_kwargs"] == {"density": 0.08}
    with pytest.raises(ValueError, match="density"):
        train.train(
            "ppo", "RadarAvoid2D-v0", out=str(tmp_path / "b"), env_kwargs={"density": 0.08}, curriculum=True, **common
        )
    meta = train.train("ppo", "RadarAvoid2D-v0", out=str(tmp_path / "c"), env_kwargs={"jitter": 5.0}, **common)
    assert meta["curriculum"] is not None  # other kwargs keep the default curriculum
