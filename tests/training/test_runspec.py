"""RunSpec and the one training path: validation, the same spec on both backends, several vehicles, resume.

Budgets are tiny (a few hundred to a few thousand env steps): the tests check that each path runs,
writes the same records and loads back, not that a policy learns.
"""

from __future__ import annotations

import json
import os
import re
import signal

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from radar_avoid_gym.training import spec as spec_mod  # noqa: E402
from radar_avoid_gym.training import train  # noqa: E402
from radar_avoid_gym.training.agents import load_run  # noqa: E402
from radar_avoid_gym.training.fieldmix import FIELD_MIXES  # noqa: E402
from radar_avoid_gym.training.spec import RunSpec  # noqa: E402

ENV = "RadarAvoid2D-v0"
TINY = {"field": "empty", "start": [0.0, 0.0], "goal": [6.0, 0.0], "max_episode_steps": 60}
SB3_TINY = {"n_steps": 32, "batch_size": 32, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[16, 16])"}
RLLIB_TINY = {"train_batch_size_per_learner": 128, "minibatch_size": 64, "num_epochs": 1, "fcnet_hiddens": [16, 16]}
SB3_OPTIONS = dict(progress_bar=False, tensorboard=False, verbose=0)
QUIET = dict(log=lambda *a, **k: None)


def _spec(backend: str, **kw) -> RunSpec:
    base = dict(
        algo="ppo",
        env_id=ENV,
        backend=backend,
        env_kwargs=TINY,
        timesteps=256,
        seed=1,
        n_envs=2,
        eval_freq=128,
        eval_episodes=2,
        curriculum=False,
        hyperparams=SB3_TINY if backend == "sb3" else RLLIB_TINY,
    )
    base.update(kw)
    return RunSpec(**base)


def _options(backend: str) -> dict:
    return dict(SB3_OPTIONS) if backend == "sb3" else dict(verbose=0)


# ----------------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "kw, needle",
    [
        ({"algo": "a2c"}, r"unknown algo 'a2c' for backend sb3; allowed: ppo, sac, td3, recurrent-ppo"),
        ({"algo": "sac", "backend": "rllib"}, r"unknown algo 'sac' for backend rllib; allowed: ppo"),
        ({"env_id": "CartPole-v1"}, r"unknown env id 'CartPole-v1'; allowed: RadarAvoid2D-v0"),
        ({"backend": "jax"}, r"unknown backend 'jax'; allowed: sb3, rllib"),
        ({"timesteps": 0}, r"timesteps must be an integer in \[1, 10_000_000_000\], got 0"),
        ({"timesteps": 2.5}, r"timesteps must be an integer in \[1, 10_000_000_000\], got 2.5"),
        ({"seed": -1}, r"seed must be an integer in \[0, 2_147_483_647\], got -1"),
        ({"seed": True}, r"seed must be an integer in \[0, 2_147_483_647\], got True"),
        ({"n_envs": 5000}, r"n_envs must be an integer in \[1, 4096\], got 5000"),
        ({"frame_stack": 65}, r"frame_stack must be an integer in \[0, 64\], got 65"),
        ({"checkpoint_freq": 0}, r"checkpoint_freq must be an integer in \[1, 10_000_000_000\], got 0"),
        ({"eval_freq": -3}, r"eval_freq must be an integer in \[1, 10_000_000_000\], got -3"),
        ({"eval_episodes": 10**5}, r"eval_episodes must be an integer in \[1, 10000\], got 100000"),
        ({"vehicles": 0}, r"vehicles must be an integer in \[1, 256\], got 0"),
        ({"vehicles": 257}, r"vehicles must be an integer in \[1, 256\], got 257"),
        ({"residual_scale": 0.0}, r"residual_scale must be a number in \(0, 2\], got 0.0"),
        ({"residual_scale": float("nan")}, r"residual_scale must be a number in \(0, 2\], got nan"),
        ({"residual": "nope"}, r"residual law 'nope' is unknown; allowed:"),
        ({"shield": 1}, r"shield must be True or False, got 1"),
        ({"curriculum": "yes"}, r"curriculum must be True, False or None, got 'yes'"),
        ({"normalize": 0}, r"normalize must be True, False or None, got 0"),
        ({"env_kwargs": {1: 2}}, r"env_kwargs must be None or a dict with string keys"),
        ({"hyperparams": [1]}, r"hyperparams must be None or a dict with string keys"),
        (
            {"field_mix": "nowhere"},
            r"unknown field mix 'nowhere' \(field_mix\); known: " + re.escape(", ".join(FIELD_MIXES)),
        ),
        (
            {"env_kwargs": {"field_mix": "nowhere"}},
            r"unknown field mix 'nowhere' \(env_kwargs field_mix\); known: suite2d",
        ),
        ({"field_mix": "suite2d", "curriculum": True}, r"curriculum and field_mix contradict each other"),
        ({"independent": True}, r"independent \(one policy per vehicle\) needs vehicles >= 2"),
        ({"vehicles": 2, "curriculum": True}, r"vehicles >= 2 \(the multi-vehicle env\) trains without curriculum"),
        ({"vehicles": 2, "residual": "turn"}, r"trains without residual"),
        ({"backend": "rllib", "residual": "turn"}, r"backend rllib does not support residual"),
        ({"vehicles": 2, "independent": True}, r"backend sb3 does not support independent"),
    ],
)
def test_runspec_refuses_unknown_or_out_of_range_values(kw, needle):
    base = dict(algo="ppo", env_id=ENV)
    with pytest.raises(ValueError, match=needle):
        RunSpec(**{**base, **kw})


def test_runspec_is_frozen_normalised_and_plain_data():
    kw = {"field": "empty", "field_mix": "suite2d"}
    s = RunSpec("ppo", ENV, env_kwargs=kw, seed=np.int64(3), timesteps=1000)
    with pytest.raises(AttributeError):
        s.seed = 4  # type: ignore[misc]
    assert s.field_mix == "suite2d" and "field_mix" not in s.env_kwargs  # one place for the mix
    assert s.gym_env_kwargs() == {"field": "empty", "field_mix": "suite2d"}
    kw["field"] = "forest"  # the spec holds its own copy
    assert s.env_kwargs["field"] == "empty"
    assert type(s.seed) is int and s.seed == 3
    d = json.loads(json.dumps(s.as_dict()))
    assert d["backend"] == "sb3" and d["vehicles"] == 1 and RunSpec(**d) == s
    with pytest.raises(ValueError, match="vehicles must be an integer"):
        s.replace(vehicles=-1)
    assert s.replace(backend="rllib").backend == "rllib"


def test_support_table_names_what_each_backend_trains():
    assert set(spec_mod.SUPPORT["shield"]) == {"sb3", "rllib"}
    assert set(spec_mod.SUPPORT["curriculum"]) == {"sb3", "rllib"} and spec_mod.SUPPORT["independent"] == ("rllib",)
    assert RunSpec("ppo", ENV, backend="rllib", curriculum=True).features() == ["curriculum"]
    assert set(spec_mod.SUPPORT["normalize"]) == {"sb3", "rllib"}
    s = RunSpec("ppo", ENV, backend="rllib", shield=True, memory_shield=True, frame_stack=4, field_mix="suite2d")
    assert set(s.features()) == {"shield", "memory_shield", "frame_stack", "field_mix"}


def test_checkpoint_cadence_default_is_one_rule_for_both_backends():
    assert spec_mod.default_checkpoint_freq(1000) == 100
    assert spec_mod.default_checkpoint_freq(1000, 40) == 40
    assert spec_mod.default_checkpoint_freq(5) == 1
    sb3 = train.SB3Backend(**SB3_OPTIONS).plan(_spec("sb3", timesteps=640))
    rl = train.RLlibBackend(verbose=0).plan(_spec("rllib", timesteps=640))
    assert sb3["checkpoint_freq"] == rl["checkpoint_freq"] == 64
    assert sb3["eval_freq"] == rl["eval_freq"] == 128 and sb3["eval_episodes"] == rl["eval_episodes"] == 2


def test_cli_options_become_a_runspec(tmp_path):
    cli = [
        "--algo",
        "ppo",
        "--env",
        ENV,
        "--out",
        str(tmp_path / "r"),
        "--timesteps",
        "256",
        "--no-curriculum",
        "--env-kwargs",
        "field:'empty'",
        "--hyperparams",
        "n_steps:32",
        "batch_size:32",
    ]
    a, _ = train.validate_args([*cli, "--vehicles", "3", "--shield", "--n-envs", "2"])
    s = train.spec_from_args(a, a.parsed_env_kwargs, a.parsed_hyperparams)
    assert s.vehicles == 3 and s.shield and s.n_envs == 2 and s.backend == "sb3" and s.normalize is None
    a, _ = train.validate_args([*cli, "--no-normalize", "--memory-shield", "--n-envs", "2"])
    s = train.spec_from_args(a, a.parsed_env_kwargs, a.parsed_hyperparams)
    assert s.normalize is False and s.memory_shield and s.vehicles == 1
    for extra, needle in (
        (["--vehicles", "0"], "argument --vehicles: expected an integer in [1, 256]"),
        (["--vehicles", "2", "--independent"], "--independent (one policy per vehicle) is for --backend rllib only"),
        (["--independent"], "--independent (one policy per vehicle) is for --backend rllib only"),
        (
            ["--backend", "rllib", "--vehicles", "2", "--frame-stack", "4"],
            "frame_stack with vehicles >= 2 is not supported on the rllib backend",
        ),
    ):
        with pytest.raises(SystemExit) as e:
            train.validate_args([*cli, *extra])
        assert e.value.code == 2
    assert train.main([*cli, "--backend", "rllib", "--residual", "turn"]) == 2  # the rllib backend's exit code
    assert not (tmp_path / "r").exists()


# ----------------------------------------------------------------------------------- shields per vehicle
def test_shields_apply_to_every_vehicle_slot_of_the_multi_vehicle_vecenv():
    from radar_avoid_gym.training.envs import env_info, make_vec
    from radar_avoid_gym.training.shield import MemoryShield, layout_for, shield_actions

    kw = {"field": "forest", "density": 0.08}
    info = env_info(ENV, kw)
    layout = layout_for(info["dim"], info["bins"], info["params"])
    for memory in (False, True):
        venv, backend = make_vec(ENV, 2, 0, kw, shield=True, memory_shield=memory, vehicles=3)
        assert backend == "native" and venv.num_envs == 6
        inner = venv.unwrapped
        seen = []
        step_async = inner.step_async
        inner.step_async = lambda a: (seen.append(np.array(a)), step_async(a))[1]
        ref = MemoryShield(info["dim"], info["bins"], info["params"]) if memory else None
        obs = venv.reset()
        starts = np.ones(6, bool)
        changed = 0
        for _ in range(30):
            e = obs[:, layout.slices["radar_axis"]]
            act = (e / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-9)).astype(np.float32)  # at the radar
            want = ref(obs, act, starts) if memory else shield_actions(obs, act, layout, info["params"])
            obs, _, dones, _ = venv.step(act)
            assert seen[-1].shape == (6, 2)
            np.testing.assert_allclose(seen[-1], want, atol=1e-6)  # every slot through the shield, on its own obs
            changed += int(np.sum(np.linalg.norm(seen[-1] - act, axis=1) > 1e-4))
            starts = np.asarray(dones, bool)
        assert changed > 0  # the forest gave returns: the shield acted on some slots
        venv.close()


@pytest.mark.ray
def test_shields_apply_to_every_vehicle_of_the_rllib_multi_agent_env():
    pytest.importorskip("ray")
    from radar_avoid_gym.training.envs import env_info
    from radar_avoid_gym.training.rllib_backend import WRAPPERS_KEY, make_multi_env
    from radar_avoid_gym.training.shield import MemoryShield, layout_for, shield_actions

    kw = {"field": "forest", "density": 0.08}
    info = env_info(ENV, kw)
    layout = layout_for(info["dim"], info["bins"], info["params"])
    for memory in (False, True):
        env = make_multi_env(
            {**kw, "dim": 2, "num_vehicles": 3, WRAPPERS_KEY: {"shield": True, "memory_shield": memory}}
        )
        seen = []
        step = env.par_env.step
        env.par_env.step = lambda acts: (seen.append({a: np.array(v) for a, v in acts.items()}), step(acts))[1]
        ref = MemoryShield(info["dim"], info["bins"], info["params"]) if memory else None
        obs, _ = env.reset(seed=3)
        agents = list(env.possible_agents)
        last = np.stack([obs[a] for a in agents])
        starts = np.ones(3, bool)
        changed = 0
        for _ in range(20):
            if not env.agents:
                break
            e = last[:, layout.slices["radar_axis"]]
            act = (e / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-9)).astype(np.float32)
            flying = [a for a in agents if a in env.agents]
            want = ref(last, act, starts) if memory else shield_actions(last, act, layout, info["params"])
            obs, _, _, _, _ = env.step({a: act[agents.index(a)] for a in flying})
            starts[:] = False
            for a in flying:  # every vehicle's command through the shield, from its own observation
                k = agents.index(a)
                np.testing.assert_allclose(seen[-1][a], want[k], atol=1e-6)
                changed += int(np.linalg.norm(seen[-1][a] - act[k]) > 1e-4)
            for a, o in obs.items():
                last[agents.index(a)] = o
        assert changed > 0
        env.close()


# ----------------------------------------------------------------------------------- the same spec on both backends
@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    pytest.importorskip("tree")
    if ray.is_initialized():  # pragma: no cover - another module left it running
        ray.shutdown()
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.fixture(params=["sb3", "rllib"])
def backend(request):
    if request.param == "rllib":
        request.getfixturevalue("local_ray")
    return request.param


SHARED_META = (
    "algo",
    "env_id",
    "env_kwargs",
    "seed",
    "eval_seeds",
    "timesteps",
    "target_timesteps",
    "resumed_from",
    "interrupted",
    "n_envs",
    "vehicles",
    "backend",
    "shield",
    "memory_shield",
    "frame_stack",
    "residual",
    "normalize",
    "checkpoint_freq",
    "eval_freq",
    "eval_episodes",
    "curriculum",
    "field_mix",
    "hyperparams",
    "train_wall_s",
    "train_wall_s_total",
    "sessions",
    "command",
    "eval",
    "spec",
)


@pytest.mark.slow
def test_the_same_runspec_trains_on_each_backend_and_loads(tmp_path, backend):
    s = _spec(backend, shield=True, frame_stack=3)
    out = tmp_path / backend
    meta = train.run(s, out=str(out), **_options(backend), **QUIET)
    assert set(SHARED_META) <= set(meta)
    assert meta["timesteps"] >= 256 and meta["target_timesteps"] == 256 and meta["checkpoint_freq"] == 25
    assert meta["shield"] is True and meta["frame_stack"] == 3 and meta["spec"] == s.as_dict()
    assert meta["backend"] == ("native" if backend == "sb3" else "rllib")
    assert meta["eval"]["timesteps"][0] == 128 if backend == "sb3" else meta["eval"]["timesteps"][0] >= 128
    on_disk = json.loads((out / "train_meta.json").read_text())
    assert on_disk["timesteps"] == meta["timesteps"] and on_disk["sessions"][-1]["end"] == "finished"
    z = np.load(out / "eval" / "evaluations.npz")  # the one evaluation record: SB3 EvalCallback's arrays
    assert z["results"].shape == z["successes"].shape == (len(meta["eval"]["timesteps"]), 2)
    run_json = json.loads((out / "run.json").read_text())["identity"]
    assert run_json["shield"] is True and run_json["frame_stack"] == 3
    policy = load_run(str(out))  # the run loads back as a policy with SB3's predict, its wrappers inside
    assert policy.frame_stack == 3 and policy.shield
    obs = np.zeros((2, 8), np.float32)
    act, _ = policy.predict(obs, episode_start=np.ones(2, bool))
    assert act.shape == (2, 2) and np.all(np.isfinite(act)) and np.all(np.linalg.norm(act, axis=1) <= 1 + 1e-6)
    # the same rule refuses this folder without --resume, on either backend
    from radar_avoid_gym.training.checkpoints import RunMismatchError

    with pytest.raises(RunMismatchError, match="already holds this run; --resume to continue it"):
        train.run(s, out=str(out), **_options(backend), **QUIET)
    with pytest.raises(RunMismatchError, match="holds a different run .*seed"):
        train.run(s.replace(seed=2), out=str(out), resume=True, **_options(backend), **QUIET)


def test_the_backend_interface_saves_what_it_loads(tmp_path):
    """build, learn, save through ``execute``; ``load`` gives the policy whose actions ``predict`` gave."""
    from radar_avoid_gym.training.backend import execute

    backend = train.SB3Backend(**SB3_OPTIONS)
    meta = execute(backend, _spec("sb3", timesteps=128, eval_freq=64), out=str(tmp_path / "run"), **QUIET)
    assert meta["timesteps"] == backend.steps == 128 and backend.history()["timesteps"] == [64, 128]
    obs = np.random.default_rng(0).uniform(-1, 1, (5, 8)).astype(np.float32)
    loaded = train.SB3Backend.load(tmp_path / "run")
    np.testing.assert_allclose(loaded.predict(obs)[0], np.clip(backend.predict(obs), -1, 1), atol=1e-6)
    with pytest.raises(ValueError, match="spec.backend is 'rllib', but this backend trains 'sb3'"):
        execute(backend, _spec("rllib"), out=str(tmp_path / "other"), **QUIET)
    with pytest.raises(ValueError, match="spec must be a RunSpec"):
        execute(backend, {"algo": "ppo"}, out=str(tmp_path / "other"), **QUIET)  # type: ignore[arg-type]
    assert not (tmp_path / "other").exists()


def test_rllib_normalises_observations_with_its_own_connector(tmp_path, local_ray):
    """RLlib's MeanStdFilter in training; its statistics saved as data beside the module; the loaded policy
    normalises as the filter did (it replays the last evaluation exactly)."""
    from radar_avoid_gym.training import rllib_backend

    out = tmp_path / "norm"
    meta = train.run(_spec("rllib", normalize=True, frame_stack=2), out=str(out), verbose=0, **QUIET)
    assert meta["normalize"] is True and json.loads((out / "run.json").read_text())["identity"]["normalize"] is True
    stats = json.loads((out / rllib_backend.FINAL_CHECKPOINT / rllib_backend.OBS_FILTER).read_text())
    assert len(stats["mean"]) == len(stats["std"]) == 16 and stats["clip"] == 10.0  # the stacked observation
    assert any(abs(m) > 1e-6 for m in stats["mean"])  # statistics of what was sampled, not the initial zeros
    policy = load_run(str(out))
    assert policy.obs_stats is not None
    last = json.loads((out / "eval" / "history.json").read_text())[-1]
    again = rllib_backend.evaluate_policy(policy, ENV, TINY, seed=1, episodes=2)
    assert again["returns"] == pytest.approx(last["returns"], rel=1e-5, abs=1e-6)
    (out / rllib_backend.FINAL_CHECKPOINT / rllib_backend.OBS_FILTER).write_text('{"mean": [0], "std": [1]}')
    from radar_avoid_gym.jsonio import RecordError

    with pytest.raises(RecordError):  # statistics are read as checked data
        load_run(str(out))
    with pytest.raises(ValueError, match="normalize with vehicles >= 2 is not supported on the rllib backend"):
        train.RLlibBackend(verbose=0).plan(_spec("rllib", normalize=True, vehicles=2, env_kwargs=TINY))


def test_rllib_trains_with_a_field_mix_and_the_memory_shield(tmp_path, local_ray):
    s = _spec("rllib", field_mix="suite2d", memory_shield=True, env_kwargs={"max_episode_steps": 60})
    meta = train.run(s, out=str(tmp_path / "mix"), verbose=0, **QUIET)
    assert meta["env_vectorization"] == "sync" and meta["memory_shield"] is True
    assert meta["field_mix"]["name"] == "suite2d" and meta["field_mix"]["episodes"] >= 1  # envs drew from the mix
    rec = json.loads(next((tmp_path / "mix" / "checkpoints").glob("step_*/radar_avoid_record.json")).read_text())
    assert rec["field_mix"]["name"] == "suite2d" and set(rec["evaluations"]) == {
        "timesteps",
        "results",
        "ep_lengths",
        "successes",
    }
    policy = load_run(str(tmp_path / "mix"))
    assert policy.memory_shield and policy.predict(np.zeros(8, np.float32))[0].shape == (2,)


@pytest.mark.slow
def test_rllib_steps_the_density_curriculum_and_resumes_its_stage(tmp_path, local_ray, monkeypatch):
    """As on SB3: each evaluation at or above the threshold moves every env runner's envs and the
    evaluation to the next stage's density; the checkpoint record keeps the stage for ``resume``."""
    from radar_avoid_gym.training import rllib_backend

    real_eval, real_set = rllib_backend.evaluate_policy, rllib_backend._set_runner_options
    flown, applied = [], []

    def always_succeeds(policy, env_id, env_kwargs, seed, episodes):  # every evaluation reaches the threshold
        flown.append(env_kwargs["density"])
        return dict(real_eval(policy, env_id, env_kwargs, seed, episodes), success_rate=1.0)

    def recording(runner, options):
        n = real_set(runner, options)
        applied.append((options["density"], n, runner.env.unwrapped.field_source.options["density"]))
        return n

    monkeypatch.setattr(rllib_backend, "evaluate_policy", always_succeeds)
    monkeypatch.setattr(rllib_backend, "_set_runner_options", recording)
    kwargs = {"start": [0.0, 0.0], "goal": [8.0, 0.0], "max_episode_steps": 60}
    s = _spec("rllib", env_kwargs=kwargs, curriculum=True, timesteps=256, checkpoint_freq=128)
    out = tmp_path / "cur"
    meta = train.run(s, out=str(out), verbose=0, **QUIET)
    cur = meta["curriculum"]
    stages = [st["density"] for st in cur["stages"]]
    hist = cur["history"]
    assert [h["stage"] for h in hist] == list(range(1, len(hist) + 1)) and all(h["advanced"] for h in hist)
    assert len(hist) >= 2 and cur["stage"] == len(hist)
    assert flown == stages[: len(hist)]  # each evaluation flew the stage it was at
    # the envs (2, native vector env) took each stage's density: the first stage at the start, then one per step up
    assert applied == [(d, 2, d) for d in stages[: len(hist) + 1]]
    assert json.loads((out / "run.json").read_text())["identity"]["curriculum"]["stages"] == cur["stages"]
    rec = json.loads((out / "checkpoints" / f"step_{meta['timesteps']}" / "radar_avoid_record.json").read_text())
    assert rec["curriculum"]["stage"] == cur["stage"] and rec["curriculum"]["history"] == hist
    applied.clear()
    more = train.run(s.replace(timesteps=384), out=str(out), resume=True, verbose=0, **QUIET)
    assert more["resumed_from"] == meta["timesteps"]
    assert applied[1][0] == stages[cur["stage"]]  # (after the build's stage 0) the restored stage, on the envs
    assert more["curriculum"]["history"][: len(hist)] == hist and more["curriculum"]["stage"] > cur["stage"]


# ----------------------------------------------------------------------------------- several vehicles
@pytest.mark.slow
def test_shared_policy_on_the_multi_vehicle_env_with_each_backend(tmp_path, backend):
    hp = (
        {"n_steps": 64, "batch_size": 128, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[16, 16])"}
        if backend == "sb3"
        else dict(RLLIB_TINY, train_batch_size_per_learner=512, minibatch_size=128)
    )
    s = _spec(
        backend,
        vehicles=4,
        n_envs=2,
        timesteps=2048,
        eval_freq=1024,
        eval_episodes=2,
        shield=True,
        env_kwargs={"field": "forest", "density": 0.01, "layout": "lanes", "max_episode_steps": 80},
        hyperparams=hp,
    )
    out = tmp_path / backend
    meta = train.run(s, out=str(out), **_options(backend), **QUIET)
    assert meta["vehicles"] == 4 and meta["timesteps"] >= 2048 and meta["multi"]["num_vehicles"] == 4
    assert meta["multi"]["layout"] == "lanes" and "layout" not in meta["env_kwargs"]  # a single-env policy's kwargs
    assert meta["eval"]["timesteps"] and meta["shield"] is True
    policy = load_run(str(out))  # the shared policy flies one vehicle of the single env unchanged
    import gymnasium as gym

    from radar_avoid_gym.multi.evaluate import fly
    from radar_avoid_gym.multi.parallel import RadarAvoidParallelEnv

    env = gym.make(ENV, **meta["env_kwargs"])
    obs, _ = env.reset(seed=0)
    act, _ = policy.predict(obs)
    assert act.shape == env.action_space.shape
    outcomes = fly(policy, RadarAvoidParallelEnv(num_vehicles=4, **meta["env_kwargs"], **{"layout": "lanes"}), seed=5)
    assert len(outcomes) == 4 and all(o.steps >= 1 for o in outcomes)


@pytest.mark.slow
def test_rllib_independent_policies_save_every_vehicles_module(tmp_path, local_ray):
    s = _spec(
        "rllib",
        vehicles=2,
        independent=True,
        n_envs=1,
        timesteps=256,
        eval_freq=256,
        eval_episodes=1,
        env_kwargs=dict(TINY, layout="lanes"),
    )
    meta = train.run(s, out=str(tmp_path / "ind"), verbose=0, **QUIET)
    assert meta["independent"] is True and meta["multi"]["independent"] is True
    from radar_avoid_gym.training.rllib_backend import FINAL_CHECKPOINT, MODULES_DIR, load_checkpoint

    folder = tmp_path / "ind" / FINAL_CHECKPOINT / MODULES_DIR
    assert sorted(p.name for p in folder.iterdir()) == ["uav_0", "uav_1"]
    p0, p1 = (load_checkpoint(folder / f"uav_{k}", meta) for k in (0, 1))
    w0 = np.concatenate([v.numpy().ravel() for v in p0.module.state_dict().values()])
    w1 = np.concatenate([v.numpy().ravel() for v in p1.module.state_dict().values()])
    assert w0.shape == w1.shape and not np.allclose(w0, w1)  # two policies, not one


# ----------------------------------------------------------------------------------- resume after an interruption
def test_resume_after_an_interrupted_run_on_the_unified_path(tmp_path, backend):
    """SIGINT during training: a final checkpoint, ``interrupted`` in the metadata; ``resume`` continues to the total."""
    out = tmp_path / backend
    s = _spec(backend, timesteps=512, eval_freq=128, checkpoint_freq=128)
    opts = _options(backend)
    if backend == "sb3":
        from stable_baselines3.common.callbacks import BaseCallback

        class Interrupt(BaseCallback):
            fired = False

            def _on_step(self) -> bool:
                if self.num_timesteps >= 160 and not self.fired:  # once (a second signal stops at once)
                    self.fired = True
                    os.kill(os.getpid(), signal.SIGINT)
                return True

        opts["extra_callbacks"] = [Interrupt()]
    else:
        fired = []

        def on_eval(rec):  # after the first evaluation, once
            if not fired:
                fired.append(rec["timesteps"])
                os.kill(os.getpid(), signal.SIGINT)

        opts["on_eval"] = on_eval
    first = train.run(s, out=str(out), **opts, **QUIET)
    assert first["interrupted"] == "SIGINT" and 0 < first["timesteps"] < 512
    stopped = first["timesteps"]
    opts.pop("extra_callbacks", None)
    opts.pop("on_eval", None)
    meta = train.run(s, out=str(out), resume=True, **opts, **QUIET)
    assert meta["resumed_from"] == stopped and meta["timesteps"] >= 512 and meta["interrupted"] is None
    assert [x["end"] for x in meta["sessions"]] == ["SIGINT", "finished"]
    assert meta["train_wall_s_total"] >= meta["train_wall_s"]
    ts = meta["eval"]["timesteps"]
    assert ts == sorted(ts) and ts[0] <= stopped < ts[-1]  # the evaluation history continues across the resume
    assert load_run(str(out)).predict(np.zeros(8, np.float32))[0].shape == (2,)
