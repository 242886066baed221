"""The bench loses nothing: kills at random moments, a full disk, a read-only folder, empty selections, executors."""

from __future__ import annotations

import csv
import errno
import io
import json
import os
import random
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from radar_avoid_gym import atomic
from radar_avoid_gym.training import bench

ARGS = ["--tiny", "--seeds", "1", "--workers", "1", "--no-agents", "-q"]
CLI = [sys.executable, "-m", "radar_avoid_gym.training.bench", *ARGS]
ENV = dict(os.environ, OMP_NUM_THREADS="1")
#: columns that are timings (the machine's load), not results
TIMING = {"decision_ms", "wall_s"}


def table(path: Path) -> list[dict]:
    rows = list(csv.DictReader(io.StringIO(path.read_text())))
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bench-uninterrupted")
    r = subprocess.run(CLI + ["--out", str(out)], env=ENV, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.slow
def test_sigkill_at_random_moments_then_rerun(tmp_path, uninterrupted):
    out = tmp_path / "b"
    rng = random.Random(3)
    kills = 0
    after_kill: list[int] = []
    for _ in range(4):
        n0 = len(list((out / "cells").glob("*.json")))
        p = subprocess.Popen(CLI + ["--out", str(out)], env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        t0 = time.monotonic()  # kill at a random moment after this run finished a cell of its own
        while p.poll() is None and len(list((out / "cells").glob("*.json"))) <= n0 and time.monotonic() - t0 < 120:
            time.sleep(0.005)
        time.sleep(rng.uniform(0.0, 0.05))
        if p.poll() is None:
            p.send_signal(signal.SIGKILL)
            kills += 1
        p.wait(timeout=120)
        after_kill.append(len(list((out / "cells").glob("*.json"))))
        if p.returncode == 0:
            break
    assert kills >= 1
    cells_before = len(list((out / "cells").glob("*.json")))
    total = json.loads((uninterrupted / "bench.json").read_text())["cells_total"]
    assert any(0 < n < total for n in after_kill), after_kill  # killed part-way at least once
    assert after_kill == sorted(after_kill)  # no finished cell was lost by a kill
    # the result files are complete and at most the last finished cell behind (a kill between the two writes)
    if (out / "bench.json").exists():
        partial = json.loads((out / "bench.json").read_text())
        assert cells_before - 1 <= partial["cells_done"] <= cells_before and partial["cells_total"] == total
        cell_rows = [r for r in table(out / "bench.csv") if not r["policy"].endswith("@best")]  # (@best: copies)
        assert len(cell_rows) == partial["cells_done"]
        # ... and the cell they miss, if any, is the newest cell file (the one written just before the kill)
        cells = sorted((out / "cells").glob("*.json"), key=lambda f: f.stat().st_mtime_ns)
        key = lambda c: (c["key"]["policy"], c["key"]["field"])  # noqa: E731
        on_disk = [key(json.loads(f.read_text())) for f in cells]
        in_results = {(r["policy"], r["field"]) for r in cell_rows}
        assert in_results <= set(on_disk) and set(on_disk[:-1]) <= in_results, (on_disk, in_results)
    else:
        assert cells_before == 1
    r = subprocess.run(CLI[:-1] + ["--resume", "--out", str(out)], env=ENV, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    if cells_before < total:
        assert f"resuming: {cells_before} of {total} cells already finished" in r.stdout
    for name in ("bench.csv", "episodes.csv"):
        assert table(out / name) == table(uninterrupted / name), name
    meta = json.loads((out / "bench.json").read_text())
    assert meta["cells_done"] == meta["cells_total"] == total
    assert not list(out.rglob(".*.tmp"))


@pytest.mark.slow
def test_rerun_reuses_finished_cells_and_fresh_does_not(tmp_path, monkeypatch):
    kw = dict(kind="tiny", seeds=1, workers=1, include_agents=False, only=["nominal", "turn"], verbose=False)
    first = bench.bench(str(tmp_path), **kw)
    ran = []
    real = bench.run_cell
    monkeypatch.setattr(bench, "run_cell", lambda job: ran.append(job.policy) or real(job))
    again = bench.bench(str(tmp_path), **kw)
    assert ran == [] and again["cells_done"] == first["cells_done"] == 8  # 2 fields x 2 laws x (dt 0.05, 0.01)
    bench.bench(str(tmp_path), **dict(kw, seeds=2))  # other seeds: other cells
    assert len(ran) == 8
    bench.bench(str(tmp_path), fresh=True, **dict(kw, seeds=2))
    assert len(ran) == 16


@pytest.mark.slow
def test_any_executor_gives_the_same_results(tmp_path):
    kw = dict(kind="tiny", seeds=1, workers=1, include_agents=False, only=["turn", "safe"], verbose=False)
    serial = bench.bench(str(tmp_path / "serial"), **kw)
    with ThreadPoolExecutor(2) as ex:
        threaded = bench.bench(str(tmp_path / "threads"), executor=ex, **kw)
    strip = lambda s: [{k: v for k, v in r.items() if k not in TIMING} for r in s]  # noqa: E731
    assert strip(serial["summary"]) == strip(threaded["summary"])
    # the job is a picklable top-level function of its arguments
    import pickle

    _, jobs = bench.plan("tiny", 1, include_agents=False, only=["turn"])
    assert pickle.loads(pickle.dumps(jobs[0])).key == jobs[0].key
    a, b = bench.run_cell(jobs[0]), bench.run_cell(pickle.loads(pickle.dumps(jobs[0])))
    assert [{k: v for k, v in r.items() if k not in TIMING} for r in a["rows"]] == [
        {k: v for k, v in r.items() if k not in TIMING} for r in b["rows"]
    ]


@pytest.mark.slow
def test_disk_full_keeps_previous_results_then_rerun_finishes(tmp_path, monkeypatch):
    kw = dict(kind="tiny", seeds=1, workers=1, include_agents=False, only=["nominal", "turn"], verbose=False)
    bench.bench(str(tmp_path), **kw)
    old = {n: (tmp_path / n).read_bytes() for n in bench.RESULT_FILES}
    real = atomic._write_all
    n_writes = []

    def full(fd, data):
        n_writes.append(1)
        if len(n_writes) > 3:
            os.write(fd, bytes(data[: len(data) // 2]))
            raise OSError(errno.ENOSPC, "No space left on device")
        real(fd, data)

    monkeypatch.setattr(atomic, "_write_all", full)
    with pytest.raises(OSError, match="No space left"):
        bench.bench(str(tmp_path), fresh=True, **kw)
    monkeypatch.setattr(atomic, "_write_all", real)
    for n in bench.RESULT_FILES:  # the results in place are the previous complete ones, not a part
        assert (tmp_path / n).read_bytes() == old[n], n
    assert not list(tmp_path.rglob(".*.tmp"))
    res = bench.bench(str(tmp_path), **kw)
    assert res["cells_done"] == res["cells_total"] == 8


def test_read_only_out_fails_before_any_cell(tmp_path, monkeypatch):
    ran = []
    monkeypatch.setattr(bench, "run_cell", lambda job: ran.append(job))

    def read_only(fd, data):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(atomic, "_write_all", read_only)
    with pytest.raises(OSError, match="bench --out .* is not writable"):
        bench.bench(str(tmp_path / "ro"), "tiny", seeds=1, workers=1, include_agents=False, verbose=False)
    assert ran == []


def test_empty_selection_is_refused_and_keeps_results(tmp_path, capsys):
    assert (
        bench.main(
            ["--tiny", "--seeds", "1", "--workers", "1", "--no-agents", "--only", "turn", "--out", str(tmp_path), "-q"]
        )
        == 0
    )
    before = (tmp_path / "bench.csv").read_bytes()
    for argv in (["--fields", "nothing"], ["--only", "zzz"], ["--no-laws", "--no-agents"]):
        with pytest.raises(SystemExit) as e:
            bench.main(["--tiny", "--out", str(tmp_path), "-q", *argv])
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "error:" in err, err
    assert (tmp_path / "bench.csv").read_bytes() == before


@pytest.mark.slow
def test_progress_says_cell_i_of_n(tmp_path, capsys):
    bench.bench(str(tmp_path), "tiny", seeds=1, workers=1, include_agents=False, only=["turn"], verbose=True)
    err = capsys.readouterr().err
    assert "cell 4 of 4" in err and "elapsed" in err and "ETA" in err
