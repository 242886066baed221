"""Training runs that lose nothing: kills at random moments, signals, broken checkpoints, other runs, full disks."""

from __future__ import annotations

import errno
import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from radar_avoid_gym import atomic  # noqa: E402
from radar_avoid_gym.training import checkpoints as ckp  # noqa: E402
from radar_avoid_gym.training import train  # noqa: E402
from radar_avoid_gym.training.checkpoints import ResumeError, RunMismatchError  # noqa: E402

TOTAL = 1024
CLI = [
    sys.executable,
    "-m",
    "radar_avoid_gym.training.train",
    "--algo",
    "ppo",
    "--env",
    "RadarAvoid2D-v0",
    "--env-kwargs",
    "field:'empty'",
    "start:[0,0]",
    "goal:[6,0]",
    "max_episode_steps:60",
    "--n-envs",
    "2",
    "--checkpoint-freq",
    "64",
    "--eval-freq",
    "64",
    "--eval-episodes",
    "2",
    "--hyperparams",
    "n_steps:32",
    "batch_size:32",
    "n_epochs:1",
    "--no-progress",
    "--no-tensorboard",
    "-v",
    "0",
    "--timesteps",
    str(TOTAL),
]
ENV = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
TINY_2D = {"field": "empty", "start": [0.0, 0.0], "goal": [6.0, 0.0], "max_episode_steps": 60}
FAST = dict(
    progress_bar=False,
    tensorboard=False,
    eval_freq=64,
    eval_episodes=2,
    checkpoint_freq=64,
    n_envs=2,
    env_kwargs=TINY_2D,
    hyperparams={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
    log=lambda *a: None,
)


def run_cli(out: Path, *extra: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(CLI + ["--out", str(out), *extra], env=ENV, capture_output=True, text=True, timeout=timeout)


def kill_at_random(out: Path, rng: random.Random, *extra: str, sig: int = signal.SIGKILL) -> int:
    """Start a run, send ``sig`` at a random moment with training left; the run's return code.

    The moment: after ``k`` (random, 1 to 4) new checkpoints of this session (of the run's 16),
    plus a random delay of up to about one checkpoint interval. So the signal lands at any phase
    (training, evaluating, writing a checkpoint) but always with many checkpoints of work still to
    do, whatever the machine's load (a fixed wall-clock delay after the first checkpoint could
    outlast a fast run). All the randomness comes from ``rng`` (seeded).
    """
    k, delay = rng.randint(1, 4), rng.uniform(0.0, 0.25)
    p = subprocess.Popen(CLI + ["--out", str(out), *extra], env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    t0 = time.monotonic()
    records = re.compile(r"rl_model_\d+_steps\.json")  # a checkpoint's record, written last

    def checkpoints() -> dict[Path, int]:
        found = {}
        for f in (out / "checkpoints").glob("rl_model_*_steps.json"):
            try:
                if records.fullmatch(f.name):
                    found[f] = f.stat().st_mtime_ns
            except FileNotFoundError:  # pragma: no cover - removed between listing and stat
                pass
        return found

    seen = checkpoints()

    def new_checkpoints() -> int:
        return sum(seen.get(f) != t for f, t in checkpoints().items())

    while time.monotonic() - t0 < 120 and p.poll() is None and new_checkpoints() < k:
        time.sleep(0.005)
    time.sleep(delay)
    if p.poll() is None:
        p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    if p.returncode != -sig and p.returncode != 128 + sig:  # say why, for the assertions of the callers
        print(f"kill_at_random: k={k} delay={delay:.3f}s rc={p.returncode}\n{err.decode(errors='replace')[-2000:]}")
    return p.returncode


def params(zip_path: Path) -> dict:
    from stable_baselines3 import PPO

    return {k: v.numpy() for k, v in PPO.load(str(zip_path), device="cpu").policy.state_dict().items()}


def assert_same_params(a: Path, b: Path) -> None:
    pa, pb = params(a), params(b)
    assert pa.keys() == pb.keys()
    for k in pa:
        np.testing.assert_array_equal(pa[k], pb[k], err_msg=k)


def record(out: Path, steps: int) -> dict:
    return json.loads(ckp.paths(out, steps)["record"].read_text())


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("uninterrupted")
    r = run_cli(out)
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.slow
@pytest.mark.parametrize("kill_seed", [0, 1])
def test_sigkill_at_random_moments_then_resume(tmp_path, uninterrupted, kill_seed):
    rng = random.Random(kill_seed)
    out = tmp_path / "run"
    rc = kill_at_random(out, rng)
    assert rc == -signal.SIGKILL, "the kill must land during training"
    meta_u = json.loads((uninterrupted / "train_meta.json").read_text())
    # resume (killed once more at a random moment, then to the end)
    rc2 = kill_at_random(out, rng, "--resume")
    r = run_cli(out, "--resume")
    assert r.returncode == 0, r.stderr
    if rc2 == -signal.SIGKILL:
        assert "resuming at" in r.stdout and f"of {TOTAL:,} steps" in r.stdout
    else:  # the second session ran to the end before its kill
        assert rc2 == 0 and f"nothing to do: already at {TOTAL:,} of {TOTAL:,} steps" in r.stdout
    meta = json.loads((out / "train_meta.json").read_text())
    assert meta["timesteps"] == meta_u["timesteps"] == TOTAL
    # the same checkpoint grid, every checkpoint complete with its statistics
    assert ckp.candidates(out) == ckp.candidates(uninterrupted)
    for n in ckp.candidates(out):
        ck, why = ckp.inspect(out, n, normalize=True)
        assert ck is not None, why
    # the first session's checkpoints are those of the uninterrupted run (same parameters, statistics, evaluations)
    first = meta["sessions"][0]
    kept = [n for n in ckp.candidates(out) if n <= first["steps"] and n <= (meta["sessions"][1]["from_steps"])]
    assert kept, meta["sessions"]
    for n in kept:
        p, q = ckp.paths(out, n), ckp.paths(uninterrupted, n)
        assert_same_params(p["model"], q["model"])
        assert json.loads(p["stats"].read_text()) == json.loads(q["stats"].read_text())
        assert record(out, n)["evaluations"] == record(uninterrupted, n)["evaluations"]
    # the evaluation history spans every session: same steps as one uninterrupted run, the file equals the meta
    h, hu = record(out, TOTAL)["evaluations"], record(uninterrupted, TOTAL)["evaluations"]
    assert h["timesteps"] == hu["timesteps"] == list(range(64, TOTAL + 1, 64))
    assert meta["eval"]["timesteps"] == h["timesteps"]
    z = np.load(out / "eval" / "evaluations.npz", allow_pickle=False)
    assert z["timesteps"].tolist() == h["timesteps"]
    np.testing.assert_allclose(z["results"].mean(axis=1), meta["eval"]["mean_reward"])
    r0 = meta["sessions"][1]["from_steps"]
    n0 = sum(t <= r0 for t in h["timesteps"])
    assert h["results"][:n0] == hu["results"][:n0]  # evaluations before the kill kept as they were
    # wall time: every session counted
    assert len(meta["sessions"]) >= 2
    assert meta["train_wall_s_total"] == pytest.approx(sum(s["wall_s"] for s in meta["sessions"]))
    assert meta["train_wall_s_total"] > meta["train_wall_s"]
    assert not list(out.rglob(".*.tmp"))  # temporary files of killed writes are removed by the next session


@pytest.mark.slow
def test_sigterm_writes_a_final_checkpoint_and_exits(tmp_path):
    out = tmp_path / "run"
    rc = kill_at_random(out, random.Random(5), sig=signal.SIGTERM)
    assert rc == 128 + signal.SIGTERM
    meta = json.loads((out / "train_meta.json").read_text())
    assert meta["interrupted"] == "SIGTERM" and 0 < meta["timesteps"] < TOTAL
    assert meta["sessions"][-1]["end"] == "SIGTERM"
    n = ckp.candidates(out)[0]
    assert n == meta["timesteps"]
    ck, why = ckp.inspect(out, n, normalize=True)
    assert ck is not None, why
    r = run_cli(out, "--resume")
    assert r.returncode == 0 and f"resuming at {n:,} of {TOTAL:,} steps" in r.stdout, r.stdout + r.stderr
    r = run_cli(out, "--resume")
    assert r.returncode == 0 and f"nothing to do: already at {TOTAL:,} of {TOTAL:,} steps" in r.stdout


def test_broken_newest_checkpoint_falls_back_and_missing_stats_are_named(tmp_path):
    out = tmp_path / "run"
    train.train("ppo", "RadarAvoid2D-v0", out=str(out), timesteps=192, seed=0, **FAST)
    assert ckp.candidates(out) == [192, 128, 64]
    ckp.paths(out, 192)["model"].write_bytes(b"")  # a kill while the zip was written (old behaviour)
    ckp.paths(out, 128)["stats"].unlink()  # a checkpoint without its statistics
    said = []
    m = train.train(
        "ppo", "RadarAvoid2D-v0", out=str(out), timesteps=256, seed=0, resume=True, **dict(FAST, log=said.append)
    )
    assert m["resumed_from"] == 64 and m["timesteps"] == 256
    assert any("192" in s and "does not match" in s for s in said), said
    assert any("128" in s and "rl_model_vecnormalize_128_steps.json is missing" in s for s in said), said
    # nothing complete: a clear error naming what is missing
    for n in ckp.candidates(out):
        ckp.paths(out, n)["record"].unlink()
    with pytest.raises(ResumeError, match=r"rl_model_\d+_steps.json is missing"):
        train.train("ppo", "RadarAvoid2D-v0", out=str(out), timesteps=320, seed=0, resume=True, **FAST)


def test_resume_without_checkpoint_is_an_error(tmp_path):
    with pytest.raises(ResumeError, match="nothing to resume"):
        train.train("ppo", "RadarAvoid2D-v0", out=str(tmp_path), timesteps=64, seed=0, resume=True, **FAST)


@pytest.mark.slow
def test_default_checkpoints_every_tenth_of_the_run(tmp_path):
    m = train.train(
        "ppo", "RadarAvoid2D-v0", out=str(tmp_path), timesteps=640, seed=0, **dict(FAST, checkpoint_freq=None)
    )
    assert m["checkpoint_freq"] == 64
    assert ckp.candidates(tmp_path) == list(range(640, 0, -64))


def test_another_run_in_out_is_refused_unless_forced(tmp_path):
    train.train("ppo", "RadarAvoid2D-v0", out=str(tmp_path), timesteps=64, seed=0, **FAST)
    with pytest.raises(RunMismatchError, match="seed"):
        train.train("ppo", "RadarAvoid2D-v0", out=str(tmp_path), timesteps=128, seed=1, resume=True, **FAST)
    with pytest.raises(RunMismatchError, match="algo"):
        train.train(
            "sac",
            "RadarAvoid2D-v0",
            out=str(tmp_path),
            timesteps=64,
            seed=0,
            **dict(FAST, hyperparams={"learning_starts": 32, "buffer_size": 1000, "batch_size": 32}),
        )
    with pytest.raises(RunMismatchError, match="already holds this run"):
        train.train("ppo", "RadarAvoid2D-v0", out=str(tmp_path), timesteps=64, seed=0, **FAST)
    m = train.train("ppo", "RadarAvoid2D-v0", out=str(tmp_path), timesteps=64, seed=1, force=True, **FAST)
    assert m["seed"] == 1 and m["resumed_from"] is None and len(m["sessions"]) == 1
    assert ckp.read_identity(tmp_path)["seed"] == 1
    # this run, killed before its first checkpoint: nothing to lose, so a plain rerun may start it again
    import shutil

    shutil.rmtree(tmp_path / "checkpoints")
    m = train.train("ppo", "RadarAvoid2D-v0", out=str(tmp_path), timesteps=64, seed=1, **FAST)
    assert m["timesteps"] == 64 and m["resumed_from"] is None


def test_unwritable_out_fails_before_any_work(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr("radar_avoid_gym.training.envs.make_vec", lambda *a, **k: calls.append(1))
    real = atomic._write_all

    def read_only(fd, data):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(atomic, "_write_all", read_only)
    with pytest.raises(OSError, match="train --out .* is not writable"):
        train.train("ppo", "RadarAvoid2D-v0", out=str(tmp_path / "ro"), timesteps=64, seed=0, **FAST)
    assert not calls
    monkeypatch.setattr(atomic, "_write_all", real)
    if os.geteuid() != 0:  # root writes into a read-only folder anyway
        ro = tmp_path / "ro2"
        ro.mkdir()
        ro.chmod(0o555)
        with pytest.raises(PermissionError, match="not writable"):
            train.train("ppo", "RadarAvoid2D-v0", out=str(ro), timesteps=64, seed=0, **FAST)


def test_disk_full_during_a_checkpoint_keeps_the_previous_ones(tmp_path, monkeypatch):
    out = tmp_path / "run"
    train.train("ppo", "RadarAvoid2D-v0", out=str(out), timesteps=128, seed=0, **FAST)
    before = {p.name: p.read_bytes() for p in (out / "checkpoints").iterdir()}
    real = atomic._write_all

    def full(fd, data):
        if len(data) > 2000:  # the model zips: the disk fills up half-way
            os.write(fd, bytes(data[: len(data) // 2]))
            raise OSError(errno.ENOSPC, "No space left on device")
        real(fd, data)

    monkeypatch.setattr(atomic, "_write_all", full)
    with pytest.raises(OSError, match="No space left"):
        train.train("ppo", "RadarAvoid2D-v0", out=str(out), timesteps=256, seed=0, resume=True, **FAST)
    monkeypatch.setattr(atomic, "_write_all", real)
    after = {p.name: p.read_bytes() for p in (out / "checkpoints").iterdir()}
    assert {k: v for k, v in after.items() if k in before} == before  # nothing complete was damaged
    assert not [n for n in after if n.endswith(".tmp")]  # the failed write cleaned up
    assert ckp.read_sessions(out)[-1]["end"].startswith("failed: OSError")
    m = train.train("ppo", "RadarAvoid2D-v0", out=str(out), timesteps=256, seed=0, resume=True, **FAST)
    assert m["timesteps"] == 256 and m["resumed_from"] == 128


def test_sigint_in_process_checkpoints_then_returns(tmp_path):
    import threading

    out = tmp_path / "run"
    first = ckp.paths(out, 64)["record"]

    def interrupt_after_first_checkpoint():
        t0 = time.monotonic()
        while not first.exists() and time.monotonic() - t0 < 60:
            time.sleep(0.002)
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt_after_first_checkpoint, daemon=True).start()
    said = []
    before = signal.getsignal(signal.SIGINT)
    m = train.train("ppo", "RadarAvoid2D-v0", out=str(out), timesteps=100_000, seed=0, **dict(FAST, log=said.append))
    assert signal.getsignal(signal.SIGINT) is before  # the handler is restored
    assert m["interrupted"] == "SIGINT" and 64 <= m["timesteps"] < 100_000 and m["timesteps"] % 64 == 0
    assert any("SIGINT: saving a checkpoint" in s for s in said) and any("stopped by SIGINT" in s for s in said)
    assert ckp.candidates(out)[0] == m["timesteps"]
    ck, why = ckp.inspect(out, m["timesteps"], normalize=True)
    assert ck is not None, why
