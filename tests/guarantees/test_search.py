"""The falsification search: deterministic under its seed, resumable from its cache, replayable."""

import json
from pathlib import Path

import numpy as np
import pytest

from radar_avoid_gym.guarantees import cli, runner
from radar_avoid_gym.guarantees.rollout import RowStreams, stream_key
from radar_avoid_gym.guarantees.search import SIZES, cell_specs, run_cell

COUNTEREXAMPLES = sorted(
    (Path(__file__).resolve().parents[2] / "radar_avoid_gym" / "guarantees" / "counterexamples").glob("*.json")
)


def _spec(law, dim, envelope, seed=0):
    return next(s for s in cell_specs(SIZES["quick"], seed, [law]) if s["dim"] == dim and s["envelope"] == envelope)


def test_row_streams_do_not_depend_on_the_batch():
    keys = [stream_key(s) for s in (3, 5, 9)]
    both = RowStreams(keys).random((3, 2))
    alone = RowStreams(keys[1:2]).random((1, 2))
    assert np.array_equal(both[1], alone[0])
    assert ((both >= 0) & (both < 1)).all() and len(np.unique(both)) == 6


@pytest.mark.slow
def test_a_cell_is_deterministic_under_its_seed():
    spec = _spec("random", 2, "outside")
    a, b = run_cell(spec), run_cell(spec)
    for rec in (a, b):
        rec.pop("wall_s"), rec.pop("fly_s"), rec.pop("episodes_per_s")
    assert a == b
    assert a["episodes"] == 32
    other = run_cell(_spec("random", 2, "outside", seed=1))
    assert other["counterexamples"] != a["counterexamples"] or other["worst_clearance"] != a["worst_clearance"]


def test_seeds_and_sizes_are_validated():
    with pytest.raises(ValueError, match="seed"):
        cell_specs(SIZES["quick"], -1)
    with pytest.raises(ValueError, match="laws"):
        cell_specs(SIZES["quick"], 0, ["warp"])


def test_the_cache_resumes_without_recomputing(tmp_path, capsys):
    pytest.importorskip("cma")  # the search extra
    out = tmp_path / "res"
    assert cli.main(["--quick", "--laws", "basic", "--out", str(out)]) == 0
    first = capsys.readouterr().out
    assert "4 cells: 0 cached, 4 to run" in first
    files = sorted((out / "cells").glob("*.json"))
    assert len(files) == 4
    stamps = [f.stat().st_mtime_ns for f in files]

    def boom(spec):
        raise AssertionError(f"recomputed {spec}")

    records = runner.run(out, SIZES["quick"], 0, ["basic"], job=boom, log=lambda s: None)
    assert len(records) == 4
    assert [f.stat().st_mtime_ns for f in files] == stamps
    # a damaged cell is run again, the others stay cached
    files[0].write_text("{not json")
    ran = []
    runner.run(out, SIZES["quick"], 0, ["basic"], job=lambda s: ran.append(s) or run_cell(s), log=lambda s: None)
    assert len(ran) == 1
    table = (out / "table.md").read_text()
    assert "| `basic` | 2D | never-critical" in table


def test_docs_section_is_written_between_the_markers(tmp_path):
    doc = tmp_path / "g.md"
    doc.write_text(f"intro\n{runner.DOC_START}\nold\n{runner.DOC_END}\nend\n")
    runner.write_doc_table(doc, "| new |\n")
    text = doc.read_text()
    assert "old" not in text and "| new |" in text and text.startswith("intro") and text.endswith("end\n")
    doc.write_text("no markers")
    with pytest.raises(ValueError, match="generated section"):
        runner.write_doc_table(doc, "x")


def test_bad_arguments_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["--seed", "-3"])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        cli.main(["--laws", "warp"])
    assert e.value.code == 2


def test_shipped_counterexamples_exist():
    assert COUNTEREXAMPLES, "no counterexample files shipped"


@pytest.mark.parametrize("path", COUNTEREXAMPLES, ids=[p.stem for p in COUNTEREXAMPLES])
def test_each_saved_counterexample_replays_to_a_collision(path):
    rec = runner.load_counterexample(path)
    assert rec["envelope"] == "outside" and rec["outside_because"]
    out, _ = runner.replay(rec)
    assert out.collision[0]
    assert out.steps[0] == rec["steps"]


def test_a_tampered_counterexample_is_refused(tmp_path):
    if not COUNTEREXAMPLES:
        pytest.skip("no counterexamples")
    rec = json.loads(COUNTEREXAMPLES[0].read_text())
    rec["field"]["radii"][0] += 0.5
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(rec))
    with pytest.raises(ValueError, match="decode"):
        runner.load_counterexample(p)
