"""Ray tests (the ``ray`` extra): bench --ray equals the local bench, retries of a lost worker,
RLlib PPO on each env into the bench, a sweep of two trials and its restore after a kill.

One local Ray instance (2 CPUs, no dashboard) serves the module; it is shut down at the end.
"""

from __future__ import annotations

import csv
import glob
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.ray, pytest.mark.slow]  # every test here starts a local Ray
ray = pytest.importorskip("ray")
pytest.importorskip("stable_baselines3")
pytest.importorskip("tree")  # RLlib's requirements (the ray extra)

from radar_avoid_gym.evaluation import evaluate, rows_to_dicts  # noqa: E402
from radar_avoid_gym.training import agents, bench, rllib_backend  # noqa: E402
from radar_avoid_gym.training.distributed import RayExecutor  # noqa: E402

TINY_2D = {"field": "empty", "start": [0.0, 0.0], "goal": [6.0, 0.0], "max_episode_steps": 60}
TINY_3D = {"field": "empty", "start": [0.0, 0.0, 5.0], "goal": [6.0, 0.0, 5.0], "max_episode_steps": 60}
RLLIB_TINY = {"train_batch_size_per_learner": 128, "minibatch_size": 64, "num_epochs": 1, "fcnet_hiddens": [16, 16]}


@pytest.fixture(scope="module")
def ray_address():
    if ray.is_initialized():  # pragma: no cover - another module left it running
        ray.shutdown()
    ctx = ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ctx.address_info["gcs_address"]
    ray.shutdown()


def _without_timing(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "decision_ms"} for r in rows]


# ----------------------------------------------------------------------------------- bench
@pytest.mark.slow
def test_bench_ray_equals_local_episode_by_episode(tmp_path, ray_address):
    local = bench.bench(str(tmp_path / "local"), "tiny", workers=1, verbose=False)
    rc = bench.main(["--tiny", "--ray", ray_address, "--out", str(tmp_path / "ray"), "-q"])
    assert rc == 0
    assert ray.is_initialized()  # the executor reused the running instance and left it alone
    on_ray = json.loads((tmp_path / "ray" / "bench.json").read_text())
    assert on_ray["cells_done"] == on_ray["cells_total"] == local["cells_total"] > 2
    ep_local = list(csv.DictReader(open(tmp_path / "local" / "episodes.csv")))
    ep_ray = list(csv.DictReader(open(tmp_path / "ray" / "episodes.csv")))
    assert len(ep_local) == len(ep_ray) > 0
    assert _without_timing(ep_local) == _without_timing(ep_ray)
    assert len(list((tmp_path / "ray" / "cells").glob("*.json"))) == local["cells_total"]  # each cell written


def test_ray_executor_reruns_a_lost_workers_task(tmp_path, ray_address):
    def _die_once(marker: str) -> int:  # local: pickled by value for the workers
        """Kill this worker process the first time (as a lost node would); return its pid the second time."""
        import os
        from pathlib import Path

        if not os.path.exists(marker):
            Path(marker).write_text("died")
            os._exit(1)
        return os.getpid()

    ex = RayExecutor(ray_address, max_retries=2)
    try:
        fut = ex.submit(_die_once, str(tmp_path / "marker"))
        assert isinstance(fut.result(timeout=120), int)
        assert (tmp_path / "marker").read_text() == "died"
    finally:
        ex.shutdown()
    assert ray.is_initialized()
    ex = RayExecutor(ray_address, max_retries=0)
    try:
        fut = ex.submit(_die_once, str(tmp_path / "marker0"))
        with pytest.raises(Exception):
            fut.result(timeout=120)
    finally:
        ex.shutdown()


def test_ray_executor_validates():
    with pytest.raises(ValueError, match="num_cpus"):
        RayExecutor(num_cpus=0)
    with pytest.raises(ValueError, match="max_retries"):
        RayExecutor(max_retries=-1)


# ----------------------------------------------------------------------------------- rllib
@pytest.mark.slow
@pytest.mark.parametrize(
    "env_id,kwargs,field", [("RadarAvoid2D-v0", TINY_2D, "forest-tiny"), ("RadarAvoid3D-v0", TINY_3D, "empty-3D-tiny")]
)
def test_rllib_ppo_checkpoint_loads_into_the_bench(tmp_path, ray_address, env_id, kwargs, field):
    out = tmp_path / "run"
    meta = rllib_backend.train_rllib(
        "ppo",
        env_id,
        out=str(out),
        timesteps=256,
        seed=3,
        env_kwargs=kwargs,
        n_envs=4,
        eval_freq=128,
        eval_episodes=2,
        checkpoint_freq=128,
        hyperparams=RLLIB_TINY,
        verbose=0,
    )
    assert meta["backend"] == "rllib" and meta["timesteps"] >= 256 and meta["env_vectorization"] == "vector_entry_point"
    assert (out / rllib_backend.FINAL_CHECKPOINT).is_dir() and rllib_backend.last_checkpoint(out)[1] >= 256
    z = np.load(out / "eval" / "evaluations.npz")
    assert z["successes"].shape == (2, 2)
    # the checkpoint through the predict adapter plays the last evaluation's episodes again, exactly
    policy = agents.load_run(str(out))
    assert isinstance(policy, rllib_backend.RLlibPolicy)
    last = json.loads((out / "eval" / "history.json").read_text())[-1]
    again = rllib_backend.evaluate_policy(policy, env_id, kwargs, seed=3, episodes=2)
    assert again["returns"] == pytest.approx(last["returns"], rel=1e-5, abs=1e-6)
    act, state = policy.predict(np.zeros(policy.module.observation_space.shape, np.float32))
    assert state is None and act.shape == policy.module.action_space.shape and np.all(np.abs(act) <= 1)
    # ... and the bench takes it unchanged, as a run, shielded and memory-shielded
    res = bench.bench(
        str(tmp_path / "b"),
        "tiny",
        workers=1,
        runs={"rl": str(out)},
        include_laws=False,
        include_agents=False,
        fields=[field],
        verbose=False,
    )
    import hashlib

    assert (
        bench._policy_fingerprint("run", "rl", {"rl": str(out)}) != hashlib.sha256().hexdigest()[:16]
    )  # weights hashed
    names = {s["policy"] for s in res["summary"]}
    assert names == {"run:rl", "shielded-run:rl", "memshield-run:rl"}
    case = next(c for c in bench.suite("tiny") if c.label == field)
    rows = rows_to_dicts(
        evaluate(
            policy,
            env_id,
            case.kwargs,
            seeds=bench.case_seeds(case),
            num_envs=case.seeds,
            max_episode_steps=case.max_steps,
        )
    )
    cell = [r for r in json.loads((tmp_path / "b" / "bench.json").read_text())["summary"] if r["policy"] == "run:rl"][0]
    assert cell["episodes"] == len(rows) and cell["success"] == np.mean([r["success"] for r in rows])


@pytest.mark.slow
def test_rllib_resume_and_native_vector_env(tmp_path, ray_address):
    out = tmp_path / "run"
    common = dict(
        out=str(out),
        seed=0,
        env_kwargs=TINY_2D,
        n_envs=2,
        eval_freq=10_000,
        eval_episodes=1,
        checkpoint_freq=128,
        hyperparams=RLLIB_TINY,
        verbose=0,
    )
    from radar_avoid_gym.cli import main

    argv = [
        "train",
        "--backend",
        "rllib",
        "--algo",
        "ppo",
        "--env",
        "RadarAvoid2D-v0",
        "--timesteps",
        "128",
        "--out",
        str(out),
        "--n-envs",
        "2",
        "--eval-freq",
        "10000",
        "--eval-episodes",
        "1",
        "--checkpoint-freq",
        "128",
        "--env-kwargs",
        *[f"{k}:{v!r}" for k, v in TINY_2D.items()],
        "--hyperparams",
        *[f"{k}:{v!r}" for k, v in RLLIB_TINY.items()],
        "-v",
        "0",
    ]
    assert main(argv) == 0
    assert json.loads((out / "train_meta.json").read_text())["command"].startswith("radar-avoid train --backend rllib")
    with pytest.raises(ValueError, match="--resume"):  # an existing run is not overwritten silently
        rllib_backend.train_rllib("ppo", "RadarAvoid2D-v0", timesteps=128, **common)
    meta = rllib_backend.train_rllib("ppo", "RadarAvoid2D-v0", timesteps=256, resume=True, **common)
    assert meta["resumed_from"] == 128 and meta["timesteps"] == 256
    # RLlib's env runner holds the package's batched vector env (one core for its n_envs) ...
    cfg = rllib_backend.build_config("RadarAvoid2D-v0", env_kwargs=TINY_2D, n_envs=3, hyperparams=RLLIB_TINY)
    algo = cfg.build_algo()
    try:
        env = algo.env_runner.env.unwrapped
        assert type(env).__name__ == "RadarAvoid2DVectorEnv" and env.num_envs == 3
    finally:
        algo.stop()
    with pytest.raises(ValueError, match="unknown RLlib PPO hyperparameter"):
        rllib_backend.build_config("RadarAvoid2D-v0", hyperparams={"learning_rate": 1e-3})
    with pytest.raises(ValueError, match="allowed: ppo"):
        rllib_backend.train_rllib("sac", "RadarAvoid2D-v0", out=str(tmp_path / "x"))


# ----------------------------------------------------------------------------------- sweep
SWEEP = """
name: {name}
storage: {storage}
max_concurrent: 1
train:
  backend: sb3
  algo: ppo
  env_id: RadarAvoid2D-v0
  timesteps: 1024
  n_envs: 2
  eval_freq: 64
  eval_episodes: 2
  checkpoint_freq: 64
  tensorboard: false
  env_kwargs: {{field: empty, start: [0.0, 0.0], goal: [6.0, 0.0], max_episode_steps: 60}}
  hyperparams: {{n_steps: 32, batch_size: 32, n_epochs: 1}}
search:
  seed: {{grid: [0, 1]}}
heldout: {{suite: tiny, fields: [forest-tiny], episodes: 2}}
"""


@pytest.mark.slow
def test_sweep_two_trials_table_and_restore_after_a_kill(tmp_path, ray_address):
    spec = tmp_path / "sweep.yml"
    spec.write_text(SWEEP.format(name="two", storage=tmp_path / "sweeps"))
    exp = tmp_path / "sweeps" / "two"
    env = dict(os.environ, TUNE_GLOBAL_CHECKPOINT_S="0")  # save Tune's experiment state at every step
    cmd = [sys.executable, "-m", "radar_avoid_gym.cli", "sweep", str(spec), "--ray", ray_address, "-q"]
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 420  # a liveness bound, generous for a loaded 2-core machine
    try:  # kill the driver once one trial is finished and the other has a training checkpoint
        while True:
            runs = glob.glob(str(exp / "runs" / "*"))
            finished = [d for d in runs if os.path.exists(f"{d}/trial_result.json")]
            # a complete training checkpoint: its record (rl_model_<N>_steps.json) is written last
            midway = [
                d
                for d in runs
                if d not in finished
                and any(
                    re.fullmatch(r"rl_model_\d+_steps\.json", Path(f).name)
                    for f in glob.glob(f"{d}/checkpoints/rl_model_*_steps.json")
                )
            ]
            if finished and midway:
                break
            assert p.poll() is None, (
                "the sweep ended before it could be killed midway: " + p.stderr.read().decode()[-800:]
            )
            assert time.time() < deadline, "the sweep made no progress"
            time.sleep(0.05)
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    assert not os.path.exists(f"{midway[0]}/trial_result.json")
    r = subprocess.run(cmd + ["--resume"], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    rows = list(csv.DictReader(open(exp / "sweep.csv")))
    assert len(rows) == 2 and {row["status"] for row in rows} == {"DONE"}
    assert sorted(row["seed"] for row in rows) == ["0", "1"]
    assert all(0.0 <= float(row["heldout_success"]) <= 1.0 and row["heldout_episodes"] == "2" for row in rows)
    md = (exp / "sweep.md").read_text()
    assert all(Path(d).name in md for d in runs)
    # the finished trial was not run again; the interrupted one restarted once, from its checkpoint
    starts = {Path(d).name: Path(d, "starts.txt").read_text().count("\n") for d in runs}
    assert starts[Path(finished[0]).name] == 1 and starts[Path(midway[0]).name] == 2
    meta = json.loads(Path(midway[0], "train_meta.json").read_text())
    assert meta["resumed_from"] is not None and meta["timesteps"] >= 1024
    # Tune received the evaluations during training as well as the final result
    results = [json.loads(line) for line in open(glob.glob(str(exp / "run_trial_*" / "result.json"))[0])]
    assert any("eval_success" in x and "heldout_success" not in x for x in results)
    assert "heldout_success" in results[-1]
    # a new sweep into the same folder is refused (resume it instead)
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--resume" in r.stderr


SWEEP_VEHICLES = """
name: vehicles
storage: {storage}
max_concurrent: 2
train:
  backend: sb3
  algo: ppo
  env_id: RadarAvoid2D-v0
  timesteps: 256
  n_envs: 2
  eval_freq: 256
  eval_episodes: 1
  tensorboard: false
  env_kwargs: {{field: empty, start: [0.0, 0.0], goal: [6.0, 0.0], max_episode_steps: 40}}
  hyperparams: {{n_steps: 32, batch_size: 32, n_epochs: 1}}
search:
  vehicles: {{grid: [1, 2]}}
heldout: {{suite: tiny, fields: [forest-tiny], episodes: 1}}
"""


@pytest.mark.slow
def test_a_sweep_over_the_number_of_vehicles_trains_shared_policies(tmp_path, ray_address):
    from radar_avoid_gym.training import sweep

    spec = tmp_path / "sweep.yml"
    spec.write_text(SWEEP_VEHICLES.format(storage=tmp_path / "sweeps"))
    assert sweep.main([str(spec), "--ray", ray_address, "-q"]) == 0
    exp = tmp_path / "sweeps" / "vehicles"
    rows = list(csv.DictReader(open(exp / "sweep.csv")))
    assert sorted(r["vehicles"] for r in rows) == ["1", "2"] and {r["status"] for r in rows} == {"DONE"}
    for r in rows:
        meta = json.loads((Path(r["run"]) / "train_meta.json").read_text())
        assert meta.get("vehicles", 1) == int(r["vehicles"]) and meta["timesteps"] >= 256
        if int(r["vehicles"]) > 1:
            assert meta["multi"]["num_vehicles"] == 2  # one policy shared by both vehicles of every field
        assert 0.0 <= float(r["heldout_success"]) <= 1.0
