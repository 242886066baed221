"""A two-node Ray cluster on this machine, and what survives the loss of its worker node.

``ray.cluster_utils.Cluster`` starts a head node and, for each test, one worker node (one CPU
and an 80 MB object store each, node death detected within about 2 s); the project's commands
connect to it by address (``--ray HOST:PORT``), as to a cluster of several machines. Each test
kills the worker node (``remove_node(allow_graceful=False)``: its raylet and workers are
SIGKILLed) from a thread once the first result is on disk, and checks that

* nothing finished before the kill is lost or rewritten (same bytes, same file);
* the run completes on the remaining node (RLlib: a rerun with ``--resume``, as the project says);
* the results equal those of a one-node run, timing columns aside.

The storage folder (``--out``, ``--storage``) is ``tmp_path``: on one machine every node sees it,
as every machine of a real cluster sees an NFS mount.
"""

from __future__ import annotations

import csv
import glob
import hashlib
import json
import os
import signal
import re
import subprocess
import sys
import threading
import time
import zipfile
from pathlib import Path
from typing import Callable, Optional

import pytest

pytestmark = [pytest.mark.ray, pytest.mark.slow]

ray = pytest.importorskip("ray")
pytest.importorskip("stable_baselines3")
pytest.importorskip("tree")  # RLlib's requirements (the ray extra)

from ray.cluster_utils import Cluster  # noqa: E402

from radar_avoid_gym.training import bench, rllib_backend, sweep  # noqa: E402

OBJECT_STORE = 80 * 2**20
#: node death noticed after ~2 s of missed health checks (Ray's default is ~30 s)
FAST_DEATH = {"health_check_initial_delay_ms": 0, "health_check_period_ms": 500, "health_check_failure_threshold": 4}
#: a liveness bound for each run on the loaded 2-core machine
DEADLINE_S = 300


@pytest.fixture(scope="module")
def cluster():
    if ray.is_initialized():  # pragma: no cover - another module left it running
        ray.shutdown()
    cl = Cluster(
        initialize_head=True,
        head_node_args=dict(
            num_cpus=1, object_store_memory=OBJECT_STORE, include_dashboard=False, _system_config=FAST_DEATH
        ),
    )
    ray.init(address=cl.address, log_to_driver=False)
    yield cl
    ray.shutdown()
    cl.shutdown()


@pytest.fixture
def worker(cluster):
    """A worker node for one test (it is killed there; removed here if it is still up)."""
    node = cluster.add_node(num_cpus=1, object_store_memory=OBJECT_STORE)
    cluster.wait_for_nodes()
    _wait(lambda: ray.cluster_resources().get("CPU", 0) >= 2, "the worker node's CPU to join")
    yield node
    if node in cluster.worker_nodes:
        cluster.remove_node(node, allow_graceful=False)
    _wait(lambda: _alive_nodes() == 1, "the cluster to shrink back to its head")


def _wait(cond: Callable[[], bool], what: str, timeout: float = 60.0) -> None:
    t = time.time() + timeout
    while not cond():
        assert time.time() < t, f"timed out waiting for {what}"
        time.sleep(0.1)


def _alive_nodes() -> int:
    return sum(1 for n in ray.nodes() if n["Alive"])


class NodeKiller:
    """Kill ``node`` from a thread once ``ready()`` is true; ``snapshot()`` is taken just before."""

    def __init__(
        self,
        cluster: Cluster,
        node,
        ready: Callable[[], bool],
        snapshot: Callable[[], dict] = dict,
        after: Optional[Callable[[], None]] = None,
    ) -> None:
        self.cluster, self.node, self.ready, self.snapshot, self.after = cluster, node, ready, snapshot, after
        self.before: Optional[dict] = None
        self.at: Optional[float] = None
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> "NodeKiller":
        self.t0 = time.time()
        self.thread.start()
        return self

    def _run(self) -> None:
        while not self.stop.is_set():
            try:
                ok = self.ready()
            except (OSError, ValueError):  # a file being written
                ok = False
            if ok:
                self.before = self.snapshot()
                # a machine that dies takes every process with it: the node's workers are killed with its
                # raylet (a worker left running would go on writing its trial's files to the shared folder)
                doomed = _processes_under(self.node.all_processes["raylet"][0].process.pid)
                for pid in doomed:
                    try:
                        os.kill(pid, signal.SIGKILL)
                    except ProcessLookupError:
                        pass
                self.cluster.remove_node(self.node, allow_graceful=False)
                self.at = time.time() - self.t0
                if self.after is not None:
                    self.after()
                return
            time.sleep(0.02)

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(timeout=60)
        self.run_s = time.time() - self.t0


def _files(paths) -> dict:
    """path -> (bytes, inode, mtime_ns): equal only for a file neither rewritten nor replaced."""
    out = {}
    for p in map(Path, paths):
        st = p.stat()
        out[str(p)] = (p.read_bytes(), st.st_ino, st.st_mtime_ns)
    return out


def _untimed(rows: list[dict], drop=("decision_ms", "wall_s")) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in drop} for r in rows]


def _csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _processes_under(pid: int) -> list[int]:
    """The live descendants of ``pid`` (from /proc)."""
    parent = {}
    for p in os.listdir("/proc"):
        if p.isdigit():
            try:
                parent[int(p)] = int(Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                pass
    out = []
    for p in parent:
        q = p
        while q in parent and q not in (pid, 0, 1):
            q = parent[q]
        if q == pid and p != pid:
            out.append(p)
    return out


def _tasks_on(node, name: str) -> int:
    """How many of ``node``'s worker processes are executing the task ``name`` (Ray titles them ``ray::NAME``)."""
    n = 0
    for p in _processes_under(node.all_processes["raylet"][0].process.pid):
        try:
            n += (
                Path(f"/proc/{p}/cmdline")
                .read_bytes()
                .split(b"\0")[0]
                .decode(errors="replace")
                .startswith(f"ray::{name}")
            )
        except OSError:
            pass
    return n


# ----------------------------------------------------------------------------------- bench
def test_bench_loses_no_cell_to_a_lost_node(tmp_path, cluster, worker):
    args = ["--tiny", "--no-agents", "--seeds", "6", "-q"]
    one = tmp_path / "one-node"
    assert bench.main(args + ["--workers", "1", "--out", str(one)]) == 0  # the one-node reference, no Ray
    out = tmp_path / "cluster"
    cells = out / bench.CELLS_DIR
    # killed once a cell is on disk while the worker node runs another one (lost with it, run again on the head)
    with NodeKiller(
        cluster,
        worker,
        ready=lambda: any(cells.glob("*.json")) and _tasks_on(worker, "run_cell") > 0,
        snapshot=lambda: _files(cells.glob("*.json")),
    ) as k:
        assert bench.main(args + ["--ray", cluster.address, "--out", str(out)]) == 0
    assert k.at is not None, "the bench ended before the worker node could be killed"
    res = json.loads((out / "bench.json").read_text())
    assert res["cells_done"] == res["cells_total"] > len(k.before) >= 1
    _wait(lambda: _alive_nodes() == 1, "the killed node to be marked dead")  # the rest ran on the head
    # the cells finished before the kill are still there, neither recomputed nor rewritten
    assert _files(k.before) == k.before
    # ... and the whole bench equals the one-node run, episode by episode (timing aside)
    assert _untimed(_csv(out / "episodes.csv")) == _untimed(_csv(one / "episodes.csv"))
    assert _untimed(_csv(out / "bench.csv")) == _untimed(_csv(one / "bench.csv"))
    # --resume on the remaining node: every cell is reused, none is run or written again
    after = _files(cells.glob("*.json"))
    assert len(after) == res["cells_total"]
    assert bench.main(args + ["--ray", cluster.address, "--out", str(out), "--resume"]) == 0
    assert _files(cells.glob("*.json")) == after
    print(
        f"\nbench: worker node killed at {k.at:.1f} s with {len(k.before)} of {res['cells_total']} cells on disk; "
        f"run {k.run_s:.1f} s"
    )


# ----------------------------------------------------------------------------------- sweep
SWEEP = """
name: lost-node
storage: {storage}
max_concurrent: 2
train:
  backend: sb3
  algo: ppo
  env_id: RadarAvoid2D-v0
  timesteps: {timesteps}
  n_envs: 2
  eval_freq: 192
  eval_episodes: 2
  checkpoint_freq: 64
  tensorboard: false
  env_kwargs: {env_kwargs}
  hyperparams: {hyperparams}
search:
  seed: {{grid: [0, 1, 2]}}
heldout: {{suite: tiny, fields: [forest-tiny], episodes: 2}}
"""
SWEEP_TRAIN = {
    "timesteps": 384,
    "env_kwargs": {"field": "empty", "start": [0.0, 0.0], "goal": [6.0, 0.0], "max_episode_steps": 60},
    "hyperparams": {"n_steps": 32, "batch_size": 32, "n_epochs": 1},
}


def _trials_on(node, trial_ids) -> set[str]:
    """The trials whose process runs on ``node`` (a Tune trial runs in its trial folder, named after its id)."""
    found = set()
    for p in _processes_under(node.all_processes["raylet"][0].process.pid):
        try:
            cwd = Path(os.readlink(f"/proc/{p}/cwd")).name
        except OSError:
            continue
        found |= {t for t in trial_ids if cwd.startswith("run_trial_") and f"_{t}_" in cwd}
    return found


def _hold_cpu(node_id: str):
    """An actor that holds one CPU of the node ``node_id`` until it is killed."""
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    @ray.remote(num_cpus=1)
    class Hold:
        def node(self) -> str:
            return ray.get_runtime_context().get_node_id()

    h = Hold.options(scheduling_strategy=NodeAffinitySchedulingStrategy(node_id, soft=False)).remote()
    assert ray.get(h.node.remote()) == node_id
    return h


def _policy_weights(run: Path) -> str:
    with zipfile.ZipFile(run / "model.zip") as z:
        return hashlib.sha256(z.read("policy.pth")).hexdigest()


def test_sweep_loses_no_trial_to_a_lost_node(tmp_path, cluster, worker, monkeypatch):
    monkeypatch.setenv("TUNE_GLOBAL_CHECKPOINT_S", "0")  # Tune's experiment state saved at every step
    spec = tmp_path / "sweep.yml"
    spec.write_text(SWEEP.format(storage=tmp_path / "sweeps", **{k: json.dumps(v) for k, v in SWEEP_TRAIN.items()}))
    exp = tmp_path / "sweeps" / "lost-node"

    def finished_by_tune(tid: str) -> bool:  # Tune holds the trial's final result (the held-out evaluation)
        return any(
            "heldout_success" in line
            for f in glob.glob(str(exp / f"run_trial_{tid}_*" / "result.json"))
            for line in open(f)
        )

    def state() -> tuple[list[str], list[str], set[str]]:
        ids = [Path(d).name for d in glob.glob(str(exp / "runs" / "*"))]
        done = [t for t in ids if finished_by_tune(t)]
        return ids, done, _trials_on(worker, ids)

    def steps_saved(tid: str) -> list[int]:  # the env steps of a trial's checkpoints
        names = (Path(f).name for f in glob.glob(str(exp / "runs" / tid / "checkpoints" / "rl_model_*_steps.json")))
        return [int(m.group(1)) for m in map(re.compile(r"rl_model_(\d+)_steps\.json").fullmatch, names) if m]

    # The worker node's CPU is held until a trial has finished on the head, so that the trial the worker node
    # then runs starts after it, and is killed early in its training (it cannot finish between look and kill).
    hold = _hold_cpu(worker.node_id)
    held = [True]
    last_ok = SWEEP_TRAIN["timesteps"] - 2 * 64  # the newest checkpoint at most this: two of them still ahead

    def ready() -> bool:
        ids, done, there = state()
        if done and held[0]:
            ray.kill(hold)
            held[0] = False
        return (
            bool(done)
            and bool(there)
            and not there & set(done)
            and all(0 < max(steps_saved(t), default=0) <= last_ok for t in there)
        )

    snap: dict = {}

    def snapshot() -> dict:
        ids, done, there = state()
        snap.update(done=done, lost=sorted(there))
        return _files(f for t in done for f in glob.glob(str(exp / "runs" / t / "*")) if Path(f).is_file())

    with NodeKiller(cluster, worker, ready, snapshot) as k:
        assert sweep.main([str(spec), "--ray", cluster.address, "-q"]) == 0
    assert k.at is not None, "the sweep ended before the worker node could be killed"
    _wait(lambda: _alive_nodes() == 1, "the killed node to be marked dead")  # (GCS: after its health checks)
    rows = _csv(exp / "sweep.csv")
    assert len(rows) == 3 and {r["status"] for r in rows} == {"DONE"}  # completed on the head, no --resume needed
    runs = {Path(r["run"]).name: Path(r["run"]) for r in rows}
    starts = {t: (d / "starts.txt").read_text().count("\n") for t, d in runs.items()}
    # the trials finished before the kill were not run again, their files untouched
    assert snap["done"] and all(starts[t] == 1 for t in snap["done"])
    assert _files(k.before) == k.before
    # the lost trial ran again on the head, from its last checkpoint
    assert snap["lost"] and not set(snap["lost"]) & set(snap["done"])
    for t in snap["lost"]:
        assert starts[t] == 2
        assert json.loads((runs[t] / "train_meta.json").read_text())["resumed_from"] is not None
    assert all(starts[t] == 1 for t in runs if t not in snap["lost"])
    # every trial equals the same training on one node: bit-identical weights, evaluations and held-out
    # success; the lost one equals a one-node run stopped at the same checkpoint and resumed
    import torch

    from radar_avoid_gym.training.agents import load_run
    from radar_avoid_gym.training.train import train

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as in a one-CPU Ray worker
    try:
        for row in rows:
            t, seed = Path(row["run"]).name, int(row["seed"])
            meta = json.loads((runs[t] / "train_meta.json").read_text())
            ref = tmp_path / "one-node" / t
            common = dict(
                out=str(ref),
                seed=seed,
                n_envs=2,
                eval_freq=192,
                eval_episodes=2,
                checkpoint_freq=64,
                tensorboard=False,
                env_kwargs=SWEEP_TRAIN["env_kwargs"],
                hyperparams=SWEEP_TRAIN["hyperparams"],
                progress_bar=False,
                verbose=0,
                handle_signals=False,
                log=lambda *a, **kw: None,
            )
            if meta["resumed_from"] is not None:
                train("ppo", "RadarAvoid2D-v0", timesteps=int(meta["resumed_from"]), **common)
                ref_meta = train("ppo", "RadarAvoid2D-v0", timesteps=SWEEP_TRAIN["timesteps"], resume=True, **common)
            else:
                ref_meta = train("ppo", "RadarAvoid2D-v0", timesteps=SWEEP_TRAIN["timesteps"], **common)
            assert ref_meta["timesteps"] == meta["timesteps"] and ref_meta["eval"] == meta["eval"], t
            assert _policy_weights(ref) == _policy_weights(runs[t]), t
            ho = sweep.heldout_eval(
                load_run(str(ref)), "RadarAvoid2D-v0", {"suite": "tiny", "fields": ["forest-tiny"], "episodes": 2}
            )
            assert ho["heldout_success"] == float(row["heldout_success"]), t
    finally:
        torch.set_num_threads(threads)
    print(
        f"\nsweep: worker node killed at {k.at:.1f} s (finished: {snap['done']}, lost: {snap['lost']}); "
        f"run {k.run_s:.1f} s"
    )


# ----------------------------------------------------------------------------------- rllib
RLLIB_ENV = {"field": "empty", "start": [0.0, 0.0], "goal": [6.0, 0.0], "max_episode_steps": 60}
RLLIB_HP = {"train_batch_size_per_learner": 128, "minibatch_size": 64, "num_epochs": 1, "fcnet_hiddens": [16, 16]}


RLLIB_EVAL_FREQ = 256


def _without_eval_at(ev: dict, step: int) -> dict:
    """A run's evaluation history (``train_meta.json``'s ``eval``) without its evaluation at ``step``."""
    keep = [i for i, t in enumerate(ev["timesteps"]) if t != step]
    n = len(ev["timesteps"])
    return {k: [v[i] for i in keep] if isinstance(v, list) and len(v) == n else v for k, v in ev.items()}


def _rllib_argv(out: Path, timesteps: int, address: str, *extra: str) -> list[str]:
    return [
        "train",
        "--backend",
        "rllib",
        "--algo",
        "ppo",
        "--env",
        "RadarAvoid2D-v0",
        "--timesteps",
        str(timesteps),
        "--out",
        str(out),
        "--n-envs",
        "2",
        "--num-env-runners",
        "1",
        "--eval-freq",
        str(RLLIB_EVAL_FREQ),
        "--eval-episodes",
        "2",
        "--checkpoint-freq",
        "128",
        "--ray",
        address,
        "-v",
        "0",
        "--env-kwargs",
        *[f"{k}:{v!r}" for k, v in RLLIB_ENV.items()],
        "--hyperparams",
        *[f"{k}:{v!r}" for k, v in RLLIB_HP.items()],
        *extra,
    ]


def _module(ck: Path) -> str:
    return hashlib.sha256((ck / "radar_avoid_module.pt").read_bytes()).hexdigest()


def test_rllib_training_resumes_after_a_lost_node(tmp_path, cluster, worker):
    from radar_avoid_gym.cli import main

    hold = _hold_cpu(cluster.head_node.node_id)  # so that the env runner starts on the worker node
    total = 640
    out = tmp_path / "cluster"
    ckdir = out / "checkpoints"

    def complete() -> list[Path]:  # the checkpoint folders whose record (written last) is on disk
        return [d for d in ckdir.glob("step_*") if (d / rllib_backend.RECORD_NAME).is_file()]

    def snapshot() -> dict:  # every file of the complete checkpoints (a later one may be half written)
        return _files(f for d in complete() for f in d.rglob("*") if f.is_file())

    with NodeKiller(
        cluster, worker, ready=lambda: bool(complete()), snapshot=snapshot, after=lambda: ray.kill(hold)
    ) as k:
        # a command of its own, as on a real cluster: when it ends, so do its actors
        r = subprocess.run(
            [sys.executable, "-m", "radar_avoid_gym.cli", *_rllib_argv(out, total, cluster.address)],
            capture_output=True,
            text=True,
            timeout=DEADLINE_S,
        )
        rc = r.returncode
    assert k.at is not None, "the training ended before the worker node could be killed"
    _wait(lambda: _alive_nodes() == 1, "the killed node to be marked dead")  # (GCS: after its health checks)
    # the checkpoints written before the kill are all there, untouched
    assert _files(k.before) == k.before
    free_cpu = lambda: ray.available_resources().get("CPU", 0) >= 1  # noqa: E731
    _wait(free_cpu, "the head's CPU (the first run's actors gone)")
    if rc != 0 or not (out / "rllib_checkpoint").is_dir():  # the run stopped with its env runner: --resume
        assert rc == 2, r.stderr[-2000:]  # stopped with an error (exit code 2), not hung nor killed
        assert main(_rllib_argv(out, total, cluster.address, "--resume")) == 0
    meta = json.loads((out / "train_meta.json").read_text())
    assert meta["timesteps"] >= total
    resumed = meta["resumed_from"]
    # one node: the same training, stopped at the same checkpoint (if the cluster run was) and resumed
    ref = tmp_path / "one-node"
    if resumed is not None:
        assert main(_rllib_argv(ref, resumed, cluster.address)) == 0
        assert main(_rllib_argv(ref, total, cluster.address, "--resume")) == 0
    else:
        assert main(_rllib_argv(ref, total, cluster.address)) == 0
    ref_meta = json.loads((ref / "train_meta.json").read_text())
    if resumed is not None and resumed % RLLIB_EVAL_FREQ:  # the reference's first leg ended with an evaluation
        ref_meta["eval"] = _without_eval_at(ref_meta["eval"], resumed)  # that the killed run never reached
    assert ref_meta["timesteps"] == meta["timesteps"] and ref_meta["eval"]["timesteps"] == meta["eval"]["timesteps"]
    steps = sorted(p.name for p in ckdir.glob("step_*"))
    assert steps == sorted(p.name for p in (ref / "checkpoints").glob("step_*"))
    step = lambda name: int(name.rpartition("_")[2])  # noqa: E731
    before = [s for s in steps if resumed is None or step(s) <= resumed]
    assert before and all(_module(ckdir / s) == _module(ref / "checkpoints" / s) for s in before)  # bit for bit
    ev, ref_ev = meta["eval"], ref_meta["eval"]
    n = sum(t <= (resumed or total) for t in ev["timesteps"])
    assert ev["mean_reward"][:n] == ref_ev["mean_reward"][:n]
    # after the resume: RLlib's restored run is not always bit-identical to another restore of the same
    # checkpoint, on one node too (the evaluations then differ by ~1e-5 relative)
    assert ev["mean_reward"] == pytest.approx(ref_ev["mean_reward"], rel=1e-3)
    assert ev["success_rate"] == ref_ev["success_rate"]
    exact = all(_module(ckdir / s) == _module(ref / "checkpoints" / s) for s in steps)
    on_disk = sorted({Path(p).relative_to(ckdir).parts[0] for p in k.before})
    print(
        f"\nrllib: worker node killed at {k.at:.1f} s with {on_disk} on disk; "
        f"first run rc {rc} ({r.stderr.strip().splitlines()[-1:] if rc else ''}), resumed from {resumed}; "
        f"run {k.run_s:.1f} s; after the resume bit-identical to the one-node run: {exact}"
    )
