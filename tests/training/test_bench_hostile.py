"""The bench against hostile input: planted folder links, a SIGKILLed parent, k = n Wilson intervals,
broken cells, an unbounded --workers, non-finite JSON."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from radar_avoid_gym import atomic, figures, workers
from radar_avoid_gym.jsonio import RecordError
from radar_avoid_gym.training import bench

CLI = [sys.executable, "-m", "radar_avoid_gym.training.bench"]
ENV = dict(os.environ, OMP_NUM_THREADS="1")
TINY = ["--tiny", "--seeds", "1", "--workers", "1", "--no-agents", "-q"]


def _strict(text: str) -> object:
    """``json.loads`` that fails on a bare NaN / Infinity (as strict JSON parsers do)."""

    def refuse(name: str) -> None:
        raise ValueError(f"bare {name} in JSON")

    return json.loads(text, parse_constant=refuse)


# ----------------------------------------------------------------------------------- 3: folder links
@pytest.mark.slow
def test_planted_folder_links_are_refused_and_nothing_is_written_outside(tmp_path):
    out, cells_t, results_t = tmp_path / "out", tmp_path / "elsewhere-cells", tmp_path / "elsewhere-results"
    for d in (out, cells_t, results_t):
        d.mkdir()
    (cells_t / "theirs.txt").write_text("keep")
    (cells_t / ".old.json.abc.tmp").write_text("not a temp of ours")  # what remove_stale_temps would delete
    (out / "cells").symlink_to(cells_t)
    (out / ".results").symlink_to(results_t)
    r = subprocess.run(CLI + TINY + ["--out", str(out)], env=ENV, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "error:" in r.stderr and "symbolic link" in r.stderr, r.stderr
    assert "cells" in r.stderr and "Traceback" not in r.stderr
    # nothing written (or removed) outside the folder
    assert sorted(p.name for p in cells_t.iterdir()) == [".old.json.abc.tmp", "theirs.txt"]
    assert list(results_t.iterdir()) == []
    # only .results linked: refused too, before any cell runs
    (out / "cells").unlink()
    r = subprocess.run(CLI + TINY + ["--out", str(out)], env=ENV, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and ".results" in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert list(results_t.iterdir()) == [] and not list((out / "cells").glob("*.json"))


def test_out_itself_may_be_a_link(tmp_path):
    real = tmp_path / "scratch"
    real.mkdir()
    (tmp_path / "out").symlink_to(real)
    assert bench.main(TINY + ["--only", "turn", "--fields", "forest", "--out", str(tmp_path / "out")]) == 0
    assert (real / "bench.json").exists() and len(list((real / "cells").glob("*.json"))) == 2
    assert (real / ".results").is_dir() and not (real / ".results").is_symlink()


def test_a_folder_linked_after_the_start_is_refused_at_the_write(tmp_path):
    """The writers check again at each write: a link made during the run is not written through."""
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    elsewhere.mkdir()
    out.mkdir()
    (out / "cells").symlink_to(elsewhere)
    with pytest.raises(atomic.UnsafePathError, match="cells"):
        atomic.atomic_write_json(out / "cells" / "x.json", {"a": 1}, root=out)
    with pytest.raises(atomic.UnsafePathError, match=".results"):
        os.symlink(elsewhere, out / ".results")
        atomic.atomic_write_set(out, {"bench.md": b"x"}, root=out)
    assert list(elsewhere.iterdir()) == []


# ----------------------------------------------------------------------------------- 4: orphans, --workers
def _children(pid: int) -> list[int]:
    kids = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
        except OSError:
            continue
        if int(stat[stat.rindex(")") + 2 :].split()[1]) == pid:
            kids.append(int(d))
    return kids


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2 :].split()[0] not in ("Z", "X")  # a zombie has exited


def _wait_dead(pids: list[int], limit: float) -> float:
    t0 = time.monotonic()
    while any(_alive(p) for p in pids) and time.monotonic() - t0 < limit:
        time.sleep(0.02)
    return time.monotonic() - t0


def _kill_all(pids: list[int]) -> None:
    for p in pids:
        if _alive(p):
            os.kill(p, signal.SIGKILL)


needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")


@pytest.mark.slow
@needs_proc
@pytest.mark.skipif(bench.max_workers() < 2, reason="needs 2 CPUs for 2 workers")
def test_sigkill_of_the_bench_ends_its_workers(tmp_path):
    p = subprocess.Popen(
        CLI + ["--tiny", "--seeds", "8", "--workers", "2", "--no-agents", "-q", "--out", str(tmp_path)],
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    kids: list[int] = []
    try:
        t0 = time.monotonic()
        while len(kids := _children(p.pid)) < 2 and time.monotonic() - t0 < 120 and p.poll() is None:
            time.sleep(0.02)
        assert len(kids) >= 2 and p.poll() is None, "the bench's two workers never started"
        time.sleep(0.3)  # the workers are busy with cells
        assert all(_alive(k) for k in kids)
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=30)
        waited = _wait_dead(kids, 5.0)
        assert not [k for k in kids if _alive(k)], f"workers still alive {waited:.1f} s after the bench's SIGKILL"
    finally:
        if p.poll() is None:
            p.kill()
        _kill_all(kids)


@needs_proc
def test_the_watchdog_alone_ends_an_orphaned_worker(tmp_path):
    """Without PR_SET_PDEATHSIG (other systems): the parent-watching thread ends the worker."""
    code = textwrap.dedent("""
        import multiprocessing as mp, os, sys, time
        from radar_avoid_gym import workers
        def work(parent):
            workers.exit_with_parent(parent, pdeathsig=False)
            time.sleep(120)
        if __name__ == "__main__":
            w = mp.get_context("fork").Process(target=work, args=(os.getpid(),))
            w.start()
            print(w.pid, flush=True)
            time.sleep(120)
    """)
    script = tmp_path / "parent.py"
    script.write_text(code)
    p = subprocess.Popen([sys.executable, str(script)], env=ENV, stdout=subprocess.PIPE, text=True)
    worker = int(p.stdout.readline())
    try:
        time.sleep(2 * workers.PARENT_POLL_S)
        assert _alive(worker)  # the watchdog leaves a worker with a live parent alone
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=30)
        waited = _wait_dead([worker], 5.0)
        assert not _alive(worker), f"orphaned worker alive {waited:.1f} s after its parent's SIGKILL"
    finally:
        _kill_all([worker])
        if p.poll() is None:
            p.kill()


def test_workers_is_capped_before_anything_starts(tmp_path, capsys, monkeypatch):
    hi = bench.max_workers()
    assert 1 <= hi <= (os.cpu_count() or 1)
    ran = []
    monkeypatch.setattr(bench, "run_cell", lambda job: ran.append(job))
    for bad in (str(hi + 1), "100000", "0", "-3", "2.5", "x", "1" * 5000):
        with pytest.raises(SystemExit) as e:
            bench.main(["--tiny", "--workers", bad, "--out", str(tmp_path / "w"), "-q"])
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--workers" in err and f"1..{hi}" in err, err
    for bad in (0, hi + 1, True, 2.0):
        with pytest.raises(ValueError, match=rf"--workers must be an integer in 1\.\.{hi}"):
            bench.bench(str(tmp_path / "w"), "tiny", workers=bad, verbose=False)
    assert ran == [] and not (tmp_path / "w").exists()
    assert bench.build_parser().parse_args(["--workers", str(hi)]).workers == hi


# ----------------------------------------------------------------------------------- 5: Wilson
@pytest.mark.parametrize("wilson", [bench.wilson, figures.wilson], ids=["bench", "figures"])
def test_wilson_holds_the_rate_and_stays_in_0_1(wilson):
    for n in range(1, 501):
        for k in range(n + 1):
            lo, hi = wilson(k, n)
            assert 0.0 <= lo <= k / n <= hi <= 1.0, (k, n, lo, hi)
        assert wilson(0, n)[0] == 0.0 and wilson(n, n)[1] == 1.0  # exact endpoints
        assert wilson(n, n)[0] > 0.0 and wilson(0, n)[1] < 1.0
    assert all(math.isnan(v) for v in wilson(0, 0))
    for k, n in ((-1, 5), (6, 5), (1, -1), (1.0, 5), (True, 5)):
        with pytest.raises(ValueError, match="wilson"):
            wilson(k, n)


def test_wilson_agrees_with_the_textbook_formula_inside():
    z = 1.959964
    for n in (5, 24, 128, 333):
        for k in range(1, n):
            p = k / n
            c = (p + z * z / (2 * n)) / (1 + z * z / n)
            h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
            lo, hi = bench.wilson(k, n)
            assert lo == pytest.approx(c - h, abs=1e-12) and hi == pytest.approx(c + h, abs=1e-12)


@pytest.mark.slow
def test_tiny_bench_with_4_seeds_writes_its_plot(tmp_path):
    """``bench --tiny --seeds 4`` with the laws (the crash: 4/4 successes gave a negative error bar)."""
    pytest.importorskip("matplotlib")
    out = tmp_path / "b"
    argv = ["--tiny", "--seeds", "4", "--no-agents", "--fields", "forest", "--out", str(out), "-q"]
    assert bench.main(argv) == 0
    res = bench.read_results(out)
    plotted = [s for s in res["summary"] if s["field"] == "forest-tiny" and not s["policy"].endswith("@best")]
    assert any(s["success"] == 1.0 and s["episodes"] == 4 for s in plotted)  # the case that crashed
    assert (out / "success_vs_density.png").stat().st_size > 1000 and (out / "success_vs_density.svg").exists()
    assert bench.main(argv) == 0  # the rerun from the cells, too


# ----------------------------------------------------------------------------------- 12: broken cells
@pytest.fixture(scope="module")
def cell_case(tmp_path_factory):
    """A finished bench folder of 2 cells (law:turn on the tiny forest, 2 seeds) and its jobs."""
    out = tmp_path_factory.mktemp("bench-cells")
    kw = dict(
        kind="tiny", seeds=2, workers=1, include_agents=False, only=["law:turn"], fields=["forest"], verbose=False
    )
    bench.bench(str(out), **kw)
    _, jobs = bench.plan("tiny", 2, include_agents=False, only=["law:turn"], fields=["forest"])
    return out, jobs, kw


def _valid(out: Path, job) -> dict:
    return json.loads(bench.cell_path(out, job).read_text())


BROKEN = {
    "rows of empty objects": lambda c: dict(c, rows=[{}, {}]),
    "rows of numbers": lambda c: dict(c, rows=[1, 2]),
    "a row short of a column": lambda c: dict(
        c, rows=[{k: v for k, v in r.items() if k != "success"} for r in c["rows"]]
    ),
    "a string success": lambda c: dict(c, rows=[dict(r, success="yes") for r in c["rows"]]),
    "negative steps": lambda c: dict(c, rows=[dict(r, steps=-1) for r in c["rows"]]),
    "a NaN clearance": lambda c: dict(c, rows=[dict(r, min_clearance=float("nan")) for r in c["rows"]]),
    "another policy's rows": lambda c: dict(c, rows=[dict(r, policy="law:safe") for r in c["rows"]]),
    "one row too few": lambda c: dict(c, rows=c["rows"][:1]),
    "rows not a list": lambda c: dict(c, rows={"0": 1}),
    "no wall time": lambda c: {k: v for k, v in c.items() if k != "wall_s"},
    "an extra key": lambda c: dict(c, extra=1),
    "another key": lambda c: dict(c, key=dict(c["key"], seeds=[1, 2])),
    "a list": lambda c: [c],
}


@pytest.mark.parametrize("name", list(BROKEN))
def test_a_broken_cell_is_a_record_error_and_a_redo(cell_case, name):
    out, jobs, _ = cell_case
    job = jobs[0]
    path = out / "mutated.json"
    path.write_text(json.dumps(BROKEN[name](_valid(out, job))))
    with pytest.raises(RecordError, match="bench cell .*mutated.json"):
        bench.read_cell(path, job)
    said: list[str] = []
    assert bench.load_cell(path, job, log=said.append) is None
    assert len(said) == 1 and "mutated.json" in said[0] and "running the cell again" in said[0]


@pytest.mark.parametrize(
    "text", ["[" * 100_000 + "]" * 100_000, '{"key": ' * 5000 + "1" + "}" * 5000, "not json", "", "\udcff"]
)
def test_deep_or_junk_cell_files_are_record_errors(cell_case, tmp_path, text):
    _, jobs, _ = cell_case
    path = tmp_path / "junk.json"
    path.write_bytes(text.encode("utf-8", "surrogateescape"))
    with pytest.raises(RecordError, match="junk.json"):
        bench.read_cell(path, jobs[0])
    assert bench.load_cell(path, jobs[0]) is None


def test_a_linked_cell_file_is_not_followed(cell_case, tmp_path):
    out, jobs, _ = cell_case
    (tmp_path / "c.json").symlink_to(bench.cell_path(out, jobs[0]))
    with pytest.raises(RecordError, match="symbolic link"):
        bench.read_cell(tmp_path / "c.json", jobs[0])


def test_null_reads_back_as_nan_where_a_column_may_be_nan(cell_case, tmp_path):
    out, jobs, _ = cell_case
    c = _valid(out, jobs[0])
    c["rows"] = [dict(r, success=False, timeout=True, time_to_goal=None, path_ratio=float("nan")) for r in c["rows"]]
    path = tmp_path / "c.json"
    path.write_text(json.dumps(c))  # (a bare NaN, as cells written before strict JSON hold)
    rows = bench.read_cell(path, jobs[0])["rows"]
    assert all(math.isnan(r["time_to_goal"]) and math.isnan(r["path_ratio"]) for r in rows)
    assert bench.summarize_cell(rows)["success"] == 0.0


def test_bench_reruns_broken_cells_with_a_warning(cell_case, tmp_path, capsys):
    src, jobs, kw = cell_case
    out = tmp_path / "b"
    import shutil

    shutil.copytree(src, out, symlinks=True)
    bad = {j.policy: bench.cell_path(out, j) for j in jobs}
    bad["law:turn"].write_text(json.dumps(dict(_valid(out, jobs[0]), rows=[{}, {}])))
    bad["law:turn@dt=0.01"].write_text("[" * 100_000 + "]" * 100_000)
    good = _valid(src, jobs[0])
    assert (
        bench.main(
            [
                "--tiny",
                "--seeds",
                "2",
                "--workers",
                "1",
                "--no-agents",
                "--only",
                "law:turn",
                "--fields",
                "forest",
                "--out",
                str(out),
                "-q",
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    warnings = [line for line in err.splitlines() if "warning:" in line]
    assert len(warnings) == 2 and all("running the cell again" in w for w in warnings), err
    assert "Traceback" not in err
    for j in jobs:  # replaced by valid cells with the same episodes
        again = bench.read_cell(bench.cell_path(out, j), j)
        assert len(again["rows"]) == 2
    strip = lambda rows: [{k: v for k, v in r.items() if k != "decision_ms"} for r in rows]  # noqa: E731
    assert (
        strip(bench.read_cell(bench.cell_path(out, jobs[0]), jobs[0])["rows"])
        == strip(bench.read_cell(bench.cell_path(src, jobs[0]), jobs[0])["rows"])
        != []
    )
    assert good["key"] == _valid(out, jobs[0])["key"]


def test_a_malformed_run_folder_is_a_one_line_error(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    for text in ("[" * 100_000, json.dumps({"env_id": 3}), json.dumps([1])):
        (run / "train_meta.json").write_text(text)
        with pytest.raises(SystemExit) as e:
            bench.main(["--tiny", "--no-laws", "--no-agents", "--run", f"r={run}", "--out", str(tmp_path / "o"), "-q"])
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "train_meta.json" in err, err


# ----------------------------------------------------------------------------------- strict JSON
def test_result_set_and_cells_are_strict_json_and_read_back(cell_case):
    out, jobs, _ = cell_case
    text = (out / "bench.json").read_text()
    data = _strict(text)  # no bare NaN / Infinity
    for cell in (out / "cells").glob("*.json"):
        _strict(cell.read_text())
    res = bench.read_results(out)
    assert res["cells_done"] == res["cells_total"] == 2
    assert len(res["summary"]) == len(data["summary"]) >= 2
    for s in res["summary"]:
        assert 0.0 <= s["success_lo"] <= s["success"] <= s["success_hi"] <= 1.0


def test_a_nan_density_is_written_as_null(tmp_path):
    kw = dict(kind="tiny", seeds=1, workers=1, include_agents=False, only=["law:turn"], fields=["empty"], verbose=False)
    res = bench.bench(str(tmp_path), **kw)
    assert all(math.isnan(s["density"]) for s in res["summary"])  # the 3D empty field has no density
    data = _strict((tmp_path / "bench.json").read_text())
    assert all(s["density"] is None for s in data["summary"])
    assert all(math.isnan(s["density"]) for s in bench.read_results(tmp_path)["summary"])


@pytest.mark.parametrize("seeds", [0, bench.MAX_SEEDS + 1, 10**12, True, 2.5])
def test_seeds_is_bounded_before_anything_is_planned(seeds):
    with pytest.raises(ValueError, match=r"--seeds must be an integer in 1\.\.10000"):
        bench.plan("tiny", seeds=seeds)


def test_seeds_cli_bound_is_one_line(capsys):
    with pytest.raises(SystemExit) as e:
        bench.build_parser().parse_args(["--seeds", str(10**9)])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "--seeds" in err and "\n" not in err
